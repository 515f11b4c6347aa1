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

/// CRC-32C of `bytes`, as carried in the frame trailer. With the `std` feature, the
/// `crc32c` crate: the CPU's own CRC-32C instruction where it has one (SSE 4.2 on
/// x86-64, the CRC extension on AArch64), detected at run time, else its software
/// tables. Without `std`, [`crc32c_table`].
pub fn crc32c(bytes: &[u8]) -> u32 {
    #[cfg(feature = "std")]
    {
        ::crc32c::crc32c(bytes)
    }
    #[cfg(not(feature = "std"))]
    {
        crc32c_table(bytes)
    }
}

/// CRC-32C by the `crc` crate's slice-by-16 table, on any target.
pub fn crc32c_table(bytes: &[u8]) -> u32 {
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

/// Bytes on the wire of a frame with a payload of `payload_len` bytes, delimiters
/// included: what [`encode_frame`] writes. No frame holds a run of 254 non-zero
/// bytes ([`MAX_RAW`] is 252), so COBS adds exactly one byte.
pub const fn frame_wire_len(payload_len: usize) -> usize {
    let raw_len = HEADER_LEN + payload_len + CRC_LEN;
    raw_len + raw_len.div_ceil(254) + 2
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
    let needed = frame_wire_len(payload.len());
    if out.len() < needed {
        return Err(EncodeError::BufferTooSmall { needed });
    }
    out[0] = 0;
    let n = cobs_encode(&raw[..raw_len], &mut out[1..needed - 1]);
    out[1 + n] = 0;
    Ok(n + 2)
}

/// COBS-encode `src` into `dst` (at least `src.len() + src.len().div_ceil(254)`
/// bytes, and 1 for an empty `src`); returns the encoded length. The `cobs` crate's
/// encoder is this one's test oracle.
pub fn cobs_encode(src: &[u8], dst: &mut [u8]) -> usize {
    let n = src.len();
    // Up to 253 bytes (every frame: MAX_RAW is 252) no group can be full, and the
    // encoding is the source moved one place back with each zero (and the front)
    // holding the distance to the next zero: one copy, then a store per zero,
    // into a 256-byte buffer indexed by u8 (no bounds to check).
    if n <= 253 && dst.len() > n {
        let mut buf = [0u8; 256];
        buf[1..n + 1].copy_from_slice(src);
        let mut code_at = 0u8;
        let mut at_zero = |i: usize| {
            let next = (i + 1) as u8;
            buf[usize::from(code_at)] = next.wrapping_sub(code_at);
            code_at = next;
        };
        // Eight bytes at a time: a word's zero bytes are found together.
        let words = src.chunks_exact(8);
        let tail = words.remainder();
        for (w, word) in words.enumerate() {
            let x = u64::from_le_bytes(word.try_into().expect("8 bytes"));
            let mut z = zero_bytes(x);
            while z != 0 {
                at_zero(8 * w + (z.trailing_zeros() / 8) as usize);
                z &= z - 1;
            }
        }
        let base = n - tail.len();
        for (i, &b) in tail.iter().enumerate() {
            if b == 0 {
                at_zero(base + i);
            }
        }
        buf[usize::from(code_at)] = ((n + 1) as u8).wrapping_sub(code_at);
        dst[..n + 1].copy_from_slice(&buf[..n + 1]);
        return n + 1;
    }
    cobs_encode_groups(src, dst)
}

/// The high bit of each zero byte of `x`, and no other (exact: no borrow runs from
/// one byte into the next).
fn zero_bytes(x: u64) -> u64 {
    const LOW7: u64 = 0x7F7F_7F7F_7F7F_7F7F;
    !(((x & LOW7).wrapping_add(LOW7)) | x | LOW7)
}

/// The general encoder, for sources with runs of 254 non-zero bytes: a byte at a
/// time, each written once where it belongs.
fn cobs_encode_groups(src: &[u8], dst: &mut [u8]) -> usize {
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

/// COBS-decode `src` (the bytes between two delimiters) into `dst`, a group at a
/// time; `None` if it is empty, not valid COBS, or does not fit. The `cobs` crate's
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
        let len = code - 1;
        if i + len > n || o + len > dst.len() {
            return None;
        }
        dst[o..o + len].copy_from_slice(&src[i..i + len]);
        i += len;
        o += len;
        if code != 0xFF && i < n {
            *dst.get_mut(o)? = 0;
            o += 1;
        }
    }
    Some(o)
}

/// [`cobs_decode`] in place: the decoded bytes replace the encoded ones from the
/// start of `buf`; the same result and the same `None`s (after a `None`, `buf` holds
/// no meaning).
///
/// Without a full group (code 0xFF) before the last, decoding is the bytes moved one
/// place to the front with each code byte but the first turned into the zero it
/// stands for: one move, then a walk along the codes. Sample frames have a zero
/// every few bytes, so this costs a few instructions a group instead of a call to
/// memmove or a loop per group. A full group before the last needs 256 bytes or
/// more, longer than any frame: those take the general path.
pub fn cobs_decode_in_place(buf: &mut [u8]) -> Option<usize> {
    let n = buf.len();
    if n > 0xFF {
        return cobs_decode_groups_in_place(buf);
    }
    let first = *buf.first()? as usize;
    if first == 0 {
        return None;
    }
    buf.copy_within(1..n, 0);
    let mut c = first;
    while c < n {
        // The code at encoded index c now sits at c − 1. With n ≤ 255, a code of
        // 0xFF here would end past the buffer, and is refused below.
        let code = buf[c - 1] as usize;
        if code == 0 {
            return None;
        }
        buf[c - 1] = 0;
        c += code;
    }
    (c == n).then_some(n - 1)
}

/// The general in-place decode, a group at a time (each group moves towards the
/// front: a group's code byte is at least as long as the zero it stands for).
fn cobs_decode_groups_in_place(buf: &mut [u8]) -> Option<usize> {
    let n = buf.len();
    let (mut i, mut o) = (0usize, 0usize);
    while i < n {
        let code = buf[i] as usize;
        if code == 0 {
            return None;
        }
        i += 1;
        let len = code - 1;
        if i + len > n {
            return None;
        }
        buf.copy_within(i..i + len, o);
        i += len;
        o += len;
        if code != 0xFF && i < n {
            // o < i here: the zero lands on a byte already read.
            buf[o] = 0;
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
            let Some(z) = memchr::memchr(0, rest) else {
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
        Some(decode_body(&mut self.buf[..len]))
    }
}

/// Decode the COBS bytes found between two delimiters.
fn decode_body(raw: &mut [u8]) -> Result<RawFrame, DecodeError> {
    let Some(n) = cobs_decode_in_place(raw) else {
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
    fn the_wire_length_is_what_encode_frame_writes() {
        let h = Header { version: 1, address: 1, msg_type: 0x86, seq: 0 };
        for n in 0..=MAX_PAYLOAD {
            for fill in [0x00u8, 0x5A] {
                let mut out = [0u8; MAX_WIRE];
                let got = encode_frame(h, &[fill; MAX_PAYLOAD][..n], &mut out).unwrap();
                assert_eq!(frame_wire_len(n), got, "payload {n} of {fill:#04x}");
            }
        }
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
