//! Any byte stream through the streaming decoder and the message layer: no panic,
//! bounded memory, and every frame it delivers re-encodes to a frame that decodes to
//! the same message.
#![no_main]

use gyrocompass_protocol::{encode_message, Decoder, Message, MAX_ENCODED, MAX_WIRE};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(Ok(frame)) = d.push(b) {
            if let Ok(msg) = Message::from_frame(&frame) {
                let mut out = [0u8; MAX_WIRE];
                let n = encode_message(frame.header.address, frame.header.seq, &msg, &mut out)
                    .expect("a decoded message re-encodes");
                let mut d2 = Decoder::new();
                let again: Option<_> = out[..n].iter().filter_map(|&b| d2.push(b)).next();
                let again = again.expect("one frame").expect("verifies");
                assert_eq!(Message::from_frame(&again).expect("decodes"), msg);
            }
        }
        assert!(d.pending() <= MAX_ENCODED);
    }
});
