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

/// A pseudo-terminal pair: the master (the test's end), the slave (the program's:
/// a serial line, or a terminal as stdin) and the slave's path.
#[cfg(unix)]
pub fn pty() -> (std::fs::File, std::fs::File, String) {
    use std::os::fd::FromRawFd;
    let (mut master, mut slave): (libc::c_int, libc::c_int) = (0, 0);
    // SAFETY: two out-pointers to live ints; no name buffer, termios or size asked.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(r, 0, "openpty");
    // SAFETY: `slave` is an open terminal; ttyname returns a static C string or null.
    let name = unsafe {
        let p = libc::ttyname(slave);
        assert!(!p.is_null(), "ttyname");
        std::ffi::CStr::from_ptr(p).to_string_lossy().to_string()
    };
    // SAFETY: each descriptor was just opened by openpty and is owned once, here.
    unsafe { (std::fs::File::from_raw_fd(master), std::fs::File::from_raw_fd(slave), name) }
}
