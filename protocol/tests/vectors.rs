//! Byte-exact vectors: every message of the catalogue against `fixtures/protocol/`
//! and against the worked examples of `docs/protocol.md`.
//!
//! `UPDATE_GOLDEN=1 cargo test -p gyrocompass-protocol --test vectors` rewrites
//! `fixtures/protocol/vectors.txt` from the examples in `tests/common`.

mod common;

use common::*;
use gyrocompass_protocol::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn encode(seq: u8, msg: &Message) -> Vec<u8> {
    let mut out = [0u8; MAX_WIRE];
    let n = encode_message(1, seq, msg, &mut out).unwrap();
    out[..n].to_vec()
}

fn decode_one(bytes: &[u8]) -> (Header, Message) {
    let mut d = Decoder::new();
    let mut got = Vec::new();
    for &b in bytes {
        if let Some(r) = d.push(b) {
            got.push(r.expect("frame decodes"));
        }
    }
    assert_eq!(got.len(), 1, "exactly one frame");
    let f = &got[0];
    (f.header, Message::from_frame(f).expect("message decodes"))
}

fn load_vectors() -> BTreeMap<String, Vec<u8>> {
    let text = std::fs::read_to_string(root().join("fixtures/protocol/vectors.txt"))
        .expect("fixtures/protocol/vectors.txt (regenerate with UPDATE_GOLDEN=1)");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (name, hexs) = l.split_once(':').expect("NAME: hex");
            (name.trim().to_string(), unhex(hexs))
        })
        .collect()
}

#[test]
fn vectors_file_matches_encoder_byte_for_byte() {
    let path = root().join("fixtures/protocol/vectors.txt");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        let mut s = String::from(
            "# Byte-exact frames of every message in docs/protocol.md, address 1.\n\
             # Made by: UPDATE_GOLDEN=1 cargo test -p gyrocompass-protocol --test vectors\n",
        );
        for (name, seq, msg) in examples() {
            s.push_str(&format!("{name}: {}\n", hex(&encode(seq, &msg))));
        }
        std::fs::write(&path, s).unwrap();
    }
    let vectors = load_vectors();
    assert_eq!(vectors.len(), MsgType::ALL.len(), "one vector per message type");
    for (name, seq, msg) in examples() {
        let want = vectors.get(name).unwrap_or_else(|| panic!("no vector for {name}"));
        assert_eq!(&encode(seq, &msg), want, "{name} encodes to its vector");
        let (h, m) = decode_one(want);
        assert_eq!(m, msg, "{name} decodes to its message");
        assert_eq!((h.seq, h.address, h.version), (seq, 1, PROTOCOL_VERSION));
        assert_eq!(MsgType::from_code(h.msg_type).unwrap().name(), name);
    }
}

#[test]
fn vectors_verify_with_independent_cobs_and_crc() {
    for (name, bytes) in load_vectors() {
        assert_eq!(bytes[0], 0, "{name}: leading delimiter");
        assert_eq!(*bytes.last().unwrap(), 0, "{name}: trailing delimiter");
        let inner = &bytes[1..bytes.len() - 1];
        assert!(!inner.contains(&0), "{name}: no zero inside a frame");
        let raw = cobs_decode_reference(inner).expect("valid COBS");
        let (body, crc) = raw.split_at(raw.len() - 4);
        assert_eq!(
            u32::from_le_bytes(crc.try_into().unwrap()),
            crc32c_bitwise(body),
            "{name}: CRC by the bitwise reference"
        );
    }
}

#[test]
fn crc_matches_catalogue_check_value_and_reference() {
    assert_eq!(crc32c_bitwise(b"123456789"), 0xE306_9283);
    assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    let mut x = 0x1234_5678u32;
    for len in 0..300 {
        let data: Vec<u8> = (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                x as u8
            })
            .collect();
        assert_eq!(crc32c(&data), crc32c_bitwise(&data), "length {len}");
        assert_eq!(crc32c_table(&data), crc32c_bitwise(&data), "table, length {len}");
    }
}

/// Every ```hex block of the protocol document holds lines `NAME: bytes`; each must
/// decode with this crate and equal the fixture of the same name.
#[test]
fn every_hex_example_in_the_document_decodes() {
    let doc = std::fs::read_to_string(root().join("docs/protocol.md")).unwrap();
    let vectors = load_vectors();
    let mut in_block = false;
    let mut seen = BTreeMap::new();
    for line in doc.lines() {
        if line.trim_start().starts_with("```") {
            in_block = line.trim() == "```hex";
            continue;
        }
        if in_block && !line.trim().is_empty() {
            let (name, hexs) = line.split_once(':').expect("NAME: hex in a hex block");
            let bytes = unhex(hexs);
            let (_, msg) = decode_one(&bytes);
            assert_eq!(msg.msg_type().name(), name.trim(), "document example {name}");
            assert_eq!(vectors.get(name.trim()), Some(&bytes), "document example {name} = fixture");
            seen.insert(name.trim().to_string(), ());
        }
    }
    for t in MsgType::ALL {
        assert!(seen.contains_key(t.name()), "the document has an example of {}", t.name());
        assert!(doc.contains(&format!("`{}`", t.name())), "the document names {}", t.name());
    }
}

/// The longest fixed reply the host allows for is the longest the catalogue has:
/// the constant is written once, and checked against every reply's layout here.
#[test]
fn the_longest_fixed_reply_is_the_catalogues() {
    let longest = common::examples()
        .iter()
        .filter(|(_, _, m)| !m.msg_type().is_request() && m.msg_type() != MsgType::Samples)
        .map(|(_, _, m)| m.payload_len())
        .max()
        .unwrap();
    assert_eq!(longest, gyrocompass_protocol::LONGEST_FIXED_REPLY);
}
