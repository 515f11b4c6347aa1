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

/// Ctrl-C to process `pid`, as a terminal sends it (`kill -INT`).
pub fn interrupt(pid: u32) {
    let sent = std::process::Command::new("kill").args(["-INT", &pid.to_string()]).status();
    assert!(sent.unwrap().success(), "kill -INT {pid}");
}

/// `child`'s output once it has ended, within `limit`; killed, and the test failed
/// with `what`, if it is still running then.
pub fn output_within(
    mut child: std::process::Child,
    limit: std::time::Duration,
    what: &str,
) -> std::process::Output {
    let t = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() && t.elapsed() < limit {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    if child.try_wait().unwrap().is_none() {
        let _ = child.kill();
        panic!("{what}");
    }
    child.wait_with_output().unwrap()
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
