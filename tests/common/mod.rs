//! Helpers shared by the integration tests.
#![allow(dead_code)]

use gyrocompass::sim::SimUnit;
use gyrocompass_protocol::*;

/// A minimal host that talks to a [`SimUnit`] frame by frame.
pub struct Host {
    pub seq: u8,
}

impl Host {
    pub fn frame(&mut self, m: &Message) -> Vec<u8> {
        self.seq = self.seq.wrapping_add(1);
        let mut out = [0u8; MAX_WIRE];
        let n = encode_message(1, self.seq, m, &mut out).unwrap();
        out[..n].to_vec()
    }

    pub fn decode(bytes: &[u8]) -> Vec<Message> {
        let mut d = Decoder::new();
        bytes
            .iter()
            .filter_map(|&b| d.push(b))
            .filter_map(|r| r.ok())
            .map(|f| Message::from_frame(&f).unwrap())
            .collect()
    }

    pub fn req(&mut self, u: &mut SimUnit, m: &Message) -> Message {
        let f = self.frame(m);
        let replies = u.receive(&f);
        assert_eq!(replies.len(), 1, "one reply per request");
        Host::decode(&replies[0]).remove(0)
    }
}

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_gyrocompass")
}
