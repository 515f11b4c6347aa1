//! The code-packet protocol of the 9A184-class gyrocompass measurement unit, as
//! bytes in and typed messages out, and back.
//!
//! This crate owns the wire format of `docs/protocol.md` and nothing else: it knows
//! no serial port, no clock, no thread and no allocator. The host driver, the
//! simulated unit and (one day) the unit's firmware all use it.
//!
//! Layers, bottom up:
//! - [`frame`]: COBS framing with a `0x00` delimiter on each side, a 4-byte header
//!   and a CRC-32C trailer; [`frame::encode_frame`] and the streaming
//!   [`frame::Decoder`], which resynchronises after any garbage and never delivers an
//!   unverified byte.
//! - [`message`]: the typed requests and replies of the message catalogue, with the
//!   scale factor of every raw field written beside it.
//!
//! Nothing here panics on any input, and nothing allocates: every buffer is a fixed
//! array bounded by [`frame::MAX_WIRE`].
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

#[macro_use]
mod catalogue;
pub mod frame;
pub mod message;

pub use frame::{
    cobs_decode, cobs_decode_in_place, cobs_encode, crc32c, crc32c_table, encode_frame,
    frame_wire_len, DecodeError, Decoder, EncodeError, Header, RawFrame, CRC_LEN, HEADER_LEN,
    MAX_ENCODED, MAX_PAYLOAD, MAX_RAW, MAX_WIRE, PROTOCOL_VERSION,
};
pub use message::{
    encode_message, model_str, DeviceState, Faults, Message, MessageError, MsgType, NakReason,
    Sample, SampleBatch, LONGEST_FIXED_REPLY, MAX_SAMPLES_PER_REPLY, SAMPLE_RECORD_LEN,
};
