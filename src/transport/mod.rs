//! The device boundary: one trait, [`Transport`], and its implementations, chosen
//! by an address string. The link and everything above cannot tell them apart.
//!
//! | address | transport |
//! |---|---|
//! | `/dev/ttyUSB0`, `COM3`, `serial:/dev/ttyUSB0` | serial port (the `serialport` crate) |
//! | `tcp:HOST:PORT` | TCP, for RS-485 device servers |
//! | `sim`, `sim:KEY=VALUE,…` | the in-process simulated unit |
//! | `replay:FILE` | a recorded capture, replayed strictly |

pub mod record;
pub mod replay;
pub mod serial;
pub mod sim;
pub mod tcp;

use std::io;
use std::time::Duration;

/// Bytes to and from a unit.
pub trait Transport: Send {
    /// Send bytes (a whole frame, usually).
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Receive what arrives within `timeout`; `Ok(0)` on timeout.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Let `d` of device time pass with the line quiet (a virtual clock jumps; a
    /// real line sleeps).
    fn idle(&mut self, d: Duration);
    /// This transport's monotonic clock for timeouts: wall time on a real line,
    /// device time for the in-process simulated unit's virtual clock.
    fn clock(&self) -> Duration;
    /// What this transport is, for logs and the capture header.
    fn describe(&self) -> String;
    /// The simulated unit's scenario, if this is (or replays) a simulated unit.
    fn simulated(&self) -> Option<String> {
        None
    }
    /// A phase boundary (a recorder writes it and syncs the capture to disk).
    fn mark(&mut self, _note: &str) {}
    /// The command is done: a recorder closes the capture, a replayer checks that
    /// nothing is left over.
    fn finish(&mut self, _outcome: &str) -> io::Result<()> {
        Ok(())
    }
    /// The first failure of this transport's own bookkeeping that did not stop the
    /// link (a recorder that could not write its capture).
    fn fault(&self) -> Option<String> {
        None
    }
    /// A replayer: the recorded command was interrupted at this point.
    fn interrupt_due(&self) -> bool {
        false
    }
}

/// What serial and TCP lines share: the wall clock since opening, quiet waits
/// scaled by the unit's device speed, and a read timeout that is no error.
pub(crate) struct WallClock {
    opened: std::time::Instant,
    device_speed: f64,
}

impl WallClock {
    pub(crate) fn new(device_speed: f64) -> WallClock {
        WallClock { opened: std::time::Instant::now(), device_speed: device_speed.max(1e-3) }
    }
    pub(crate) fn idle(&self, d: Duration) {
        std::thread::sleep(d.div_f64(self.device_speed));
    }
    pub(crate) fn clock(&self) -> Duration {
        self.opened.elapsed()
    }
}

/// A read that timed out is an empty read, not an error.
pub(crate) fn timeout_is_empty(r: io::Result<usize>) -> io::Result<usize> {
    match r {
        // A signal (Ctrl-C) interrupting the wait is no error: the sequencer polls for it.
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
            ) =>
        {
            Ok(0)
        }
        r => r,
    }
}

/// Options for opening a transport.
#[derive(Debug, Clone)]
pub struct OpenOptions {
    /// Baud rate for serial ports.
    pub baud: u32,
    /// Latitude the host was given, degrees (the simulated unit's default).
    pub lat_deg: f64,
    /// Device time per wall time of the unit behind a serial or TCP port: 1 for
    /// hardware; a standalone simulated unit may run faster (its `speed`), and the
    /// host's quiet waits shrink by this factor.
    pub device_speed: f64,
}

/// Open a transport from its address string.
pub fn open(address: &str, opts: &OpenOptions) -> Result<Box<dyn Transport>, OpenError> {
    if address == "sim" || address.starts_with("sim:") {
        let spec = address.strip_prefix("sim").unwrap_or("").trim_start_matches(':');
        let sc = crate::sim::Scenario::parse(spec).map_err(OpenError::Scenario)?;
        return Ok(Box::new(sim::SimTransport::new(&sc, opts.lat_deg)));
    }
    if let Some(rest) = address.strip_prefix("tcp:") {
        return Ok(Box::new(tcp::TcpTransport::connect(rest, opts.device_speed)?));
    }
    if let Some(path) = address.strip_prefix("replay:") {
        return Ok(Box::new(replay::ReplayTransport::open(std::path::Path::new(path))?));
    }
    let path = address.strip_prefix("serial:").unwrap_or(address);
    Ok(Box::new(serial::SerialTransport::open(path, opts.baud, opts.device_speed)?))
}

/// Why a transport could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The simulated unit's scenario is invalid.
    #[error("{0}")]
    Scenario(String),
    /// The serial port could not be opened.
    #[error("cannot open serial port `{path}`: {source}. Check the path (`gyrocompass ports` lists them) and your permission to use it (the `dialout` group)")]
    Serial {
        /// Port path.
        path: String,
        /// The OS error.
        source: serialport::Error,
    },
    /// The TCP connection failed.
    #[error("cannot connect to `{addr}`: {source}")]
    Tcp {
        /// Address.
        addr: String,
        /// The error.
        source: io::Error,
    },
    /// The capture could not be read.
    #[error("{0}")]
    Replay(#[from] replay::ReplayError),
}
