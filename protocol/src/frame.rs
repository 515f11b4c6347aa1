//! Framing: `0x00 · COBS(header ‖ payload ‖ CRC-32C) · 0x00`.
//!
//! The delimiter on *both* sides means that turnaround junk on a half-duplex bus (a
//! transceiver glitch, a byte from another unit) becomes its own, rejected frame and
//! never merges into a good one. There is no length field to trust: a frame is what
//! lies between two delimiters, and the CRC decides whether it is delivered.

use core::fmt;

/// The protocol version carried in every frame header. A receiver drops frames of
/// any other version with [`DecodeError::Version`].
pub const PROTOCOL_VERSION: u8 = 1;
/// Header: version, address, message type, sequence number.
pub const HEADER_LEN: usize = 4;
/// CRC-32C trailer, little-endian.
pub const CRC_LEN: usize = 4;
/// Largest payload of any message, bytes.
pub const MAX_PAYLOAD: usize = 244;
/// Largest un-encoded frame (header + payload + CRC), bytes.
pub const MAX_RAW: usize = HEADER_LEN + MAX_PAYLOAD + CRC_LEN;
/// Largest COBS-encoded frame without delimiters: COBS adds one byte per 254.
pub const MAX_ENCODED: usize = MAX_RAW + MAX_RAW.div_ceil(254);
/// Largest frame on the wire, delimiters included.
pub const MAX_WIRE: usize = MAX_ENCODED + 2;

/// CRC-32C (Castagnoli): poly 0x1EDC6F41, reflected, init and xorout 0xFFFFFFFF,
/// check value 0xE3069283 over ASCII "123456789".
/// Slice-by-16 tables (16 KiB, built at compile time): about 1.5 instructions a
/// byte against 6 for the one-table form.
static CRC32C: crc::Crc<u32, crc::Table<16>> =
    crc::Crc::<u32, crc::Table<16>>::new(&crc::CRC_32_ISCSI);

/// CRC-32C of `bytes`, as carried in the frame trailer.
pub fn crc32c(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

/// The four header bytes of every frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Header {
    /// Protocol version; [`PROTOCOL_VERSION`] for frames this crate makes.
    pub version: u8,
    /// Unit address 1–247 (the addressed unit in a request, the answering unit in a reply).
    pub address: u8,
    /// Message type code (see [`crate::MsgType`]); bit 7 set on replies.
    pub msg_type: u8,
    /// Sequence number chosen by the host; a reply echoes its request's.
    pub seq: u8,
}

/// A verified frame: header and payload, CRC already checked and stripped.
#[derive(Clone, PartialEq, Eq)]
pub struct RawFrame {
    /// The frame header.
    pub header: Header,
    len: u8,
    buf: [u8; MAX_PAYLOAD],
}

impl RawFrame {
    /// The payload bytes.
    pub fn payload(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }
}

impl fmt::Debug for RawFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RawFrame")
            .field("header", &self.header)
            .field("payload", &self.payload())
            .finish()
    }
}

/// Why a frame could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The payload is longer than [`MAX_PAYLOAD`].
    PayloadTooLong(usize),
    /// The output buffer is shorter than the encoded frame needs.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::PayloadTooLong(n) => {
                write!(f, "payload of {n} bytes exceeds the {MAX_PAYLOAD}-byte limit")
            }
            EncodeError::BufferTooSmall { needed } => {
                write!(f, "output buffer too small: {needed} bytes needed")
            }
        }
    }
}

/// Encode one frame, delimiters included, into `out`; returns the bytes written.
/// `out` of [`MAX_WIRE`] bytes is always enough.
pub fn encode_frame(header: Header, payload: &[u8], out: &mut [u8]) -> Result<usize, EncodeError> {
    if payload.len() > MAX_PAYLOAD {
        return Err(EncodeError::PayloadTooLong(payload.len()));
    }
    let raw_len = HEADER_LEN + payload.len() + CRC_LEN;
    let mut raw = [0u8; MAX_RAW];
    raw[0] = header.version;
    raw[1] = header.address;
    raw[2] = header.msg_type;
    raw[3] = header.seq;
    raw[HEADER_LEN..HEADER_LEN + payload.len()].copy_from_slice(payload);
    let crc = crc32c(&raw[..HEADER_LEN + payload.len()]);
    raw[HEADER_LEN + payload.len()..raw_len].copy_from_slice(&crc.to_le_bytes());
    let needed = raw_len + raw_len.div_ceil(254) + 2;
    if out.len() < needed {
        return Err(EncodeError::BufferTooSmall { needed });
    }
    out[0] = 0;
    let n = cobs_encode(&raw[..raw_len], &mut out[1..needed - 1]);
    out[1 + n] = 0;
    Ok(n + 2)
}

/// COBS-encode `src` into `dst` (at least `src.len() + src.len().div_ceil(254)`
/// bytes, and 1 for an empty `src`); returns the encoded length. One pass, each
/// byte written once where it belongs (frames of samples have short runs between
/// zeros, where a copy per run costs more than it saves). The `cobs` crate's
/// encoder is this one's test oracle.
pub fn cobs_encode(src: &[u8], dst: &mut [u8]) -> usize {
    let n = src.len();
    let (mut code_at, mut o, mut code) = (0usize, 1usize, 1u8);
    for (i, &b) in src.iter().enumerate() {
        if b == 0 {
            dst[code_at] = code;
            code_at = o;
            o += 1;
            code = 1;
        } else {
            dst[o] = b;
            o += 1;
            code += 1;
            if code == 0xFF {
                // A full group carries no zero; a new one starts only if bytes follow.
                dst[code_at] = code;
                if i + 1 == n {
                    return o;
                }
                code_at = o;
                o += 1;
                code = 1;
            }
        }
    }
    dst[code_at] = code;
    o
}

/// COBS-decode `src` (the bytes between two delimiters) into `dst` in one pass;
/// `None` if it is empty, not valid COBS, or does not fit. The `cobs` crate's
/// byte-at-a-time decoder is this one's test oracle.
pub fn cobs_decode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    let n = src.len();
    if n == 0 {
        return None;
    }
    let (mut i, mut o) = (0usize, 0usize);
    while i < n {
        let code = src[i] as usize;
        if code == 0 {
            return None;
        }
        i += 1;
        let end = i + code - 1;
        if end > n || o + code - 1 > dst.len() {
            return None;
        }
        while i < end {
            dst[o] = src[i];
            i += 1;
            o += 1;
        }
        if code != 0xFF && i < n {
            *dst.get_mut(o)? = 0;
            o += 1;
        }
    }
    Some(o)
}

/// Why bytes between two delimiters were not delivered as a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum DecodeError {
    /// More than [`MAX_ENCODED`] bytes arrived without a delimiter; they were dropped.
    Overlong,
    /// The bytes are not valid COBS.
    Cobs,
    /// Fewer bytes than a header and a CRC.
    TooShort(usize),
    /// The CRC does not match: the frame was corrupted.
    Crc {
        /// CRC carried in the trailer.
        received: u32,
        /// CRC computed over header and payload.
        computed: u32,
    },
    /// A verified frame of a protocol version this crate does not speak.
    Version(u8),
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Overlong => write!(f, "over {MAX_ENCODED} bytes without a delimiter"),
            DecodeError::Cobs => write!(f, "invalid COBS encoding"),
            DecodeError::TooShort(n) => {
                write!(f, "frame of {n} bytes is shorter than header and CRC")
            }
            DecodeError::Crc { received, computed } => {
                write!(
                    f,
                    "CRC mismatch: frame carries {received:#010x}, bytes give {computed:#010x}"
                )
            }
            DecodeError::Version(v) => write!(
                f,
                "frame of protocol version {v}; this program speaks version {PROTOCOL_VERSION}"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}
#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

/// Streaming frame decoder: push bytes as they arrive, get frames or errors.
///
/// Holds at most [`MAX_ENCODED`] bytes; any garbage is rejected as a unit at the next
/// delimiter, after which decoding continues with the next frame.
#[derive(Clone)]
pub struct Decoder {
    buf: [u8; MAX_ENCODED],
    len: usize,
    overlong: bool,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder waiting for the first delimiter-bounded frame.
    pub const fn new() -> Self {
        Decoder { buf: [0; MAX_ENCODED], len: 0, overlong: false }
    }

    /// Forget any partial frame (for example after a link reset).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overlong = false;
    }

    /// Bytes of a partial frame held now.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Push bytes, up to and including the first delimiter that closes a non-empty
    /// frame: returns how many were taken and that frame, if any. A caller loops
    /// over what is left. Equivalent to [`Decoder::push`] byte by byte, a run of
    /// bytes at a time.
    pub fn push_slice(&mut self, bytes: &[u8]) -> (usize, Option<Result<RawFrame, DecodeError>>) {
        let mut taken = 0;
        loop {
            let rest = &bytes[taken..];
            let Some(z) = rest.iter().position(|&b| b == 0) else {
                self.take_run(rest);
                return (bytes.len(), None);
            };
            self.take_run(&rest[..z]);
            taken += z + 1;
            if let Some(r) = self.push(0) {
                return (taken, Some(r));
            }
            if taken == bytes.len() {
                return (taken, None);
            }
        }
    }

    /// Take non-zero bytes into the partial frame.
    fn take_run(&mut self, run: &[u8]) {
        let room = MAX_ENCODED - self.len;
        if run.len() > room {
            self.buf[self.len..].copy_from_slice(&run[..room]);
            self.len = MAX_ENCODED;
            self.overlong = true;
        } else {
            self.buf[self.len..self.len + run.len()].copy_from_slice(run);
            self.len += run.len();
        }
    }

    /// Push one byte. Returns `Some` when a delimiter closes a non-empty frame.
    pub fn push(&mut self, byte: u8) -> Option<Result<RawFrame, DecodeError>> {
        if byte != 0 {
            if self.len < MAX_ENCODED {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overlong = true;
            }
            return None;
        }
        let len = core::mem::replace(&mut self.len, 0);
        if core::mem::replace(&mut self.overlong, false) {
            return Some(Err(DecodeError::Overlong));
        }
        if len == 0 {
            // Two delimiters in a row: the gap between frames.
            return None;
        }
        Some(decode_body(&self.buf[..len]))
    }
}

/// Decode the COBS bytes found between two delimiters.
fn decode_body(encoded: &[u8]) -> Result<RawFrame, DecodeError> {
    let mut raw = [0u8; MAX_ENCODED];
    let Some(n) = cobs_decode(encoded, &mut raw) else {
        return Err(DecodeError::Cobs);
    };
    if n < HEADER_LEN + CRC_LEN {
        return Err(DecodeError::TooShort(n));
    }
    if n > MAX_RAW {
        return Err(DecodeError::Overlong);
    }
    let body = n - CRC_LEN;
    let received = u32::from_le_bytes([raw[body], raw[body + 1], raw[body + 2], raw[body + 3]]);
    let computed = crc32c(&raw[..body]);
    if received != computed {
        return Err(DecodeError::Crc { received, computed });
    }
    let header = Header { version: raw[0], address: raw[1], msg_type: raw[2], seq: raw[3] };
    if header.version != PROTOCOL_VERSION {
        return Err(DecodeError::Version(header.version));
    }
    let plen = body - HEADER_LEN;
    let mut buf = [0u8; MAX_PAYLOAD];
    buf[..plen].copy_from_slice(&raw[HEADER_LEN..body]);
    Ok(RawFrame { header, len: plen as u8, buf })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_the_documented_ones() {
        assert_eq!(MAX_RAW, 252);
        assert_eq!(MAX_ENCODED, 253);
        assert_eq!(MAX_WIRE, 255);
    }

    #[test]
    fn crc_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn round_trip_max_payload_of_zeros_and_ff() {
        for fill in [0x00u8, 0xFF, 0x01] {
            let payload = [fill; MAX_PAYLOAD];
            let h = Header { version: 1, address: 1, msg_type: 0x86, seq: 0 };
            let mut out = [0u8; MAX_WIRE];
            let n = encode_frame(h, &payload, &mut out).unwrap();
            assert!(n <= MAX_WIRE);
            let mut d = Decoder::new();
            let got: [Option<_>; 1] = [out[..n].iter().filter_map(|&b| d.push(b)).next()];
            let f = got[0].clone().unwrap().unwrap();
            assert_eq!(f.header, h);
            assert_eq!(f.payload(), &payload[..]);
        }
    }

    #[test]
    fn payload_too_long_is_refused() {
        let h = Header { version: 1, address: 1, msg_type: 1, seq: 0 };
        let mut out = [0u8; 400];
        assert_eq!(
            encode_frame(h, &[0u8; MAX_PAYLOAD + 1], &mut out),
            Err(EncodeError::PayloadTooLong(MAX_PAYLOAD + 1))
        );
        assert!(matches!(
            encode_frame(h, &[0u8; 10], &mut out[..5]),
            Err(EncodeError::BufferTooSmall { .. })
        ));
    }
}
