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
#[cfg(feature = "sim")]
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
    /// Before a request: a real line waits until [`HOST_TURNAROUND`] of wall time
    /// has passed since the last byte of the unit's reply (the bus is half duplex;
    /// `docs/protocol.md` §1). Wall time whatever the unit's clock speed.
    fn turnaround(&mut self) {}
    /// When the last bytes arrived, on this transport's clock (a real line; `None`
    /// elsewhere): the instant the turnaround counts from, so a recorder stamps
    /// received bytes with it and its capture shows the gap the bus had.
    fn rx_clock(&self) -> Option<Duration> {
        None
    }
    /// The line's baud rate (for the link's timeouts: the wire time of a frame).
    fn baud(&self) -> u32 {
        115_200
    }
    /// The unit's clock was measured to run at `rate` × this transport's clock: a
    /// real line times its quiet waits (given in device time) by it.
    fn set_unit_rate(&mut self, _rate: f64) {}
    /// Whether this transport takes requests as messages ([`Transport::exchange`])
    /// instead of bytes: only an in-process simulated unit asked to (the Monte
    /// Carlo benchmark's), on its virtual clock with a clean line.
    fn carries_messages(&self) -> bool {
        false
    }
    /// One attempt of a request handed over whole, for a transport that
    /// [carries messages](Transport::carries_messages): the device time passes as
    /// if its frame of `request_wire` bytes had been sent and the reply's frame
    /// read, with the same clock as bytes would give. `Ok(None)`: no reply within
    /// `timeout` (the clock is then at its end, as after a silent wait).
    fn exchange(
        &mut self,
        _address: u8,
        _msg: &gyrocompass_protocol::Message,
        _request_wire: usize,
        _timeout: Duration,
    ) -> io::Result<Option<gyrocompass_protocol::Message>> {
        Err(io::Error::new(io::ErrorKind::Unsupported, "this transport carries bytes only"))
    }
}

/// Least wall time between the end of a reply and the next request, with a margin
/// over the protocol's 1 ms for the host's own timestamping.
pub const HOST_TURNAROUND: Duration = Duration::from_micros(1050);

/// A byte line to a unit that runs in wall time: what a serial port and a TCP
/// connection each do their own way. [`Wired`] makes a [`Transport`] of one.
pub trait Line: Send {
    /// Write all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Read what arrives within `timeout` (at least 1 ms); a timeout may be an
    /// error of kind `TimedOut` or `WouldBlock` (it is read as no bytes), a closed
    /// line is an error.
    fn read_within(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// What this line is, for logs and the capture header.
    fn describe(&self) -> String;
    /// Its baud rate, for the link's timeouts (a TCP device server's serial side
    /// is not known: the protocol's default).
    fn baud(&self) -> u32 {
        115_200
    }
}

/// A [`Line`] as a [`Transport`]: the wall clock since opening, quiet waits scaled
/// by the unit's device speed, the bus turnaround, and a read timeout that is no
/// error, written once for every real line.
pub struct Wired<L> {
    line: L,
    wall: WallClock,
}

impl<L: Line> Wired<L> {
    /// `line`, whose unit runs `device_speed` × wall time (1 for hardware).
    pub fn new(line: L, device_speed: f64) -> Wired<L> {
        Wired { line, wall: WallClock::new(device_speed) }
    }
}

impl<L: Line> Transport for Wired<L> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.line.write_all(bytes)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let r = self.line.read_within(buf, timeout.max(Duration::from_millis(1)));
        let n = timeout_is_empty(r)?;
        self.wall.note_rx(n);
        Ok(n)
    }

    fn idle(&mut self, d: Duration) {
        self.wall.idle(d)
    }

    fn turnaround(&mut self) {
        self.wall.turnaround()
    }

    fn rx_clock(&self) -> Option<Duration> {
        self.wall.rx_clock()
    }

    fn baud(&self) -> u32 {
        self.line.baud()
    }

    fn set_unit_rate(&mut self, rate: f64) {
        self.wall.set_unit_rate(rate)
    }

    fn clock(&self) -> Duration {
        self.wall.clock()
    }

    fn describe(&self) -> String {
        self.line.describe()
    }
}

/// A real line's clock: the wall time since opening, quiet waits scaled by the
/// unit's device speed.
struct WallClock {
    opened: std::time::Instant,
    device_speed: f64,
    last_rx: Option<std::time::Instant>,
}

impl WallClock {
    fn new(device_speed: f64) -> WallClock {
        WallClock {
            opened: std::time::Instant::now(),
            device_speed: device_speed.max(1e-3),
            last_rx: None,
        }
    }
    /// Bytes arrived now.
    fn note_rx(&mut self, n: usize) {
        if n > 0 {
            self.last_rx = Some(std::time::Instant::now());
        }
    }
    /// When the last bytes arrived, since opening.
    fn rx_clock(&self) -> Option<Duration> {
        self.last_rx.map(|t| t - self.opened)
    }
    /// Wait out the rest of [`HOST_TURNAROUND`] since the last bytes arrived.
    fn turnaround(&self) {
        if let Some(t) = self.last_rx {
            let since = t.elapsed();
            if since < HOST_TURNAROUND {
                std::thread::sleep(HOST_TURNAROUND - since);
            }
        }
    }
    fn idle(&self, d: Duration) {
        std::thread::sleep(d.div_f64(self.device_speed));
    }
    /// The unit's clock, as measured, replaces the speed the host was told.
    fn set_unit_rate(&mut self, rate: f64) {
        self.device_speed = rate.clamp(1e-3, 1e4);
    }
    fn clock(&self) -> Duration {
        self.opened.elapsed()
    }
}

/// A read that timed out is an empty read, not an error.
fn timeout_is_empty(r: io::Result<usize>) -> io::Result<usize> {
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
    /// Device time per wall time of the unit behind a serial or TCP port: 1 for
    /// hardware; a standalone simulated unit may run faster (its `speed`), and the
    /// host's quiet waits shrink by this factor.
    pub device_speed: f64,
    /// Put a serial port in the kernel's RS-485 mode (RTS high while sending).
    pub rs485: bool,
}

/// Where the unit is (`--port`), parsed once: a serial port, a TCP device server,
/// the in-process simulated unit with its scenario, or a capture to replay.
#[derive(Debug, Clone, PartialEq)]
pub enum PortAddress {
    /// A serial port path (`/dev/ttyUSB0`, `COM3`, or `serial:PATH`).
    Serial(String),
    /// `tcp:HOST:PORT`: an RS-485 device server.
    Tcp(String),
    /// `sim` or `sim:KEY=VALUE,…`: the simulated unit in process.
    #[cfg(feature = "sim")]
    Sim(Box<crate::sim::Scenario>),
    /// `replay:FILE`: a capture, replayed strictly.
    Replay(std::path::PathBuf),
}

impl std::str::FromStr for PortAddress {
    type Err = OpenError;

    fn from_str(address: &str) -> Result<PortAddress, OpenError> {
        let address = address.trim();
        #[cfg(not(feature = "sim"))]
        if address == "sim" || address.starts_with("sim:") {
            return Err(OpenError::Address(
                "this build has no simulated unit (built without the `sim` feature)".into(),
            ));
        }
        #[cfg(feature = "sim")]
        if address == "sim" || address.starts_with("sim:") {
            let spec = address.strip_prefix("sim").unwrap_or("").trim_start_matches(':');
            let sc = crate::sim::Scenario::parse(spec).map_err(|e| OpenError::Scenario(e.0))?;
            return Ok(PortAddress::Sim(Box::new(sc)));
        }
        if let Some(rest) = address.strip_prefix("tcp:") {
            let ok = rest
                .rsplit_once(':')
                .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
            if !ok {
                return Err(OpenError::Address(format!(
                    "`{address}`: give tcp:HOST:PORT, e.g. tcp:10.0.0.5:4001"
                )));
            }
            return Ok(PortAddress::Tcp(rest.to_string()));
        }
        if let Some(path) = address.strip_prefix("replay:") {
            return Ok(PortAddress::Replay(path.into()));
        }
        let path = address.strip_prefix("serial:").unwrap_or(address);
        if path.is_empty() {
            return Err(OpenError::Address(
                "an empty port: give a serial port, tcp:HOST:PORT, sim or replay:FILE".into(),
            ));
        }
        Ok(PortAddress::Serial(path.to_string()))
    }
}

impl std::fmt::Display for PortAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PortAddress::Serial(p) => write!(f, "{p}"),
            PortAddress::Tcp(a) => write!(f, "tcp:{a}"),
            #[cfg(feature = "sim")]
            PortAddress::Sim(sc) => match sc.spec() {
                s if s.is_empty() => write!(f, "sim"),
                s => write!(f, "sim:{s}"),
            },
            PortAddress::Replay(p) => write!(f, "replay:{}", p.display()),
        }
    }
}

impl PortAddress {
    /// The simulated unit's scenario, if this is one.
    #[cfg(feature = "sim")]
    pub fn scenario(&self) -> Option<&crate::sim::Scenario> {
        match self {
            PortAddress::Sim(sc) => Some(sc),
            _ => None,
        }
    }

    /// A simulated unit whose scenario names no latitude is put at `lat` (the
    /// site's, where the command has one); any other address is returned as it is.
    pub fn at_latitude(self, lat: Option<crate::site::Latitude>) -> PortAddress {
        match self {
            #[cfg(feature = "sim")]
            PortAddress::Sim(mut sc) => {
                if sc.lat.is_none() {
                    sc.lat = lat.map(|l| l.deg());
                }
                PortAddress::Sim(sc)
            }
            other => {
                let _ = lat;
                other
            }
        }
    }

    /// A simulated unit whose scenario names no field of its own (no `field`,
    /// `lon` or `mag_oe`) is put in the host's: with `--field earth`, the model's
    /// field at the host's longitude and date, with the host's anomaly allowance
    /// as the σ of its drawn anomaly. Any other address is returned as it is.
    pub fn in_field(
        self,
        field: &crate::field::Field,
        lon: Option<crate::site::Longitude>,
    ) -> PortAddress {
        match self {
            #[cfg(feature = "sim")]
            PortAddress::Sim(mut sc) => {
                let silent = sc.field == crate::field::FieldKind::Vehicle
                    && sc.lon.is_none()
                    && sc.mag_oe.is_none();
                if silent && field.kind == crate::field::FieldKind::Earth {
                    if let Some(lon) = lon {
                        sc.field = crate::field::FieldKind::Earth;
                        sc.lon = Some(lon.deg());
                        sc.date = sc.date.or_else(|| Some(field.date.to_string()));
                        sc.anomaly_oe = field.anomaly_oe;
                    }
                }
                PortAddress::Sim(sc)
            }
            other => {
                let _ = (field, lon);
                other
            }
        }
    }

    /// A simulated unit with its seed replaced by `seed(old)` (each survey station
    /// and repeat gets its own noise, as a real setup does); any other address is
    /// returned as it is.
    pub fn reseeded(&self, seed: impl Fn(u64) -> u64) -> PortAddress {
        match self {
            #[cfg(feature = "sim")]
            PortAddress::Sim(sc) => {
                let mut sc = sc.clone();
                sc.seed = seed(sc.seed);
                PortAddress::Sim(sc)
            }
            other => {
                let _ = &seed;
                other.clone()
            }
        }
    }

    /// Open its transport.
    pub fn open(&self, opts: &OpenOptions) -> Result<Box<dyn Transport>, OpenError> {
        if opts.rs485 && !matches!(self, PortAddress::Serial(_)) {
            return Err(OpenError::Rs485NotSerial(self.to_string()));
        }
        Ok(match self {
            #[cfg(feature = "sim")]
            PortAddress::Sim(sc) => Box::new(sim::SimTransport::new(sc, sc.lat.unwrap_or(0.0))),
            PortAddress::Tcp(a) => {
                Box::new(Wired::new(tcp::TcpLine::connect(a)?, opts.device_speed))
            }
            PortAddress::Replay(p) => Box::new(replay::ReplayTransport::open(p)?),
            PortAddress::Serial(p) => {
                Box::new(Wired::new(serial::SerialLine::open(p, opts)?, opts.device_speed))
            }
        })
    }
}

/// Why a transport could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The simulated unit's scenario is invalid.
    #[error("{0}")]
    Scenario(String),
    /// The address does not parse.
    #[error("{0}")]
    Address(String),
    /// The serial port could not be opened.
    #[error("cannot open serial port `{path}`: {source}. Check the path (`gyrocompass ports` lists them) and your permission to use it (the `dialout` group)")]
    Serial {
        /// Port path.
        path: String,
        /// The OS error.
        source: serialport::Error,
    },
    /// The port cannot be put in the kernel's RS-485 mode.
    #[error("`{path}`: the kernel's RS-485 mode could not be set ({why}). Use an adapter with automatic send-data control without asking for the mode, or enable RS-485 for this UART (device tree `linux,rs485-enabled-at-boot-time`)")]
    Rs485 {
        /// Port path.
        path: String,
        /// Why.
        why: String,
    },
    /// The kernel's RS-485 mode asked of something that is not a serial port.
    #[error("the kernel's RS-485 mode applies to a serial port, not to `{0}`")]
    Rs485NotSerial(String),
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

impl OpenError {
    /// Its class: a bad address or scenario is the caller's, a capture that cannot
    /// be replayed is the capture's, the rest the port's or the unit's.
    pub fn class(&self) -> crate::error::Class {
        use crate::error::Class;
        match self {
            OpenError::Scenario(_) | OpenError::Address(_) | OpenError::Rs485NotSerial(_) => {
                Class::Usage
            }
            OpenError::Replay(replay::ReplayError::Capture(c)) => c.class(),
            _ => Class::Unit,
        }
    }
}

#[cfg(all(test, feature = "sim"))]
mod tests {
    use super::*;

    #[test]
    fn port_addresses_parse_once_and_print_back() {
        for (s, shown) in [
            ("/dev/ttyUSB0", "/dev/ttyUSB0"),
            ("serial:COM3", "COM3"),
            ("tcp:10.0.0.5:4001", "tcp:10.0.0.5:4001"),
            ("sim", "sim"),
            ("sim:seed=7,azimuth=123.4", "sim:azimuth=123.4,seed=7"),
            ("replay:run.capture", "replay:run.capture"),
        ] {
            let a: PortAddress = s.parse().unwrap();
            assert_eq!(a.to_string(), shown);
            assert_eq!(shown.parse::<PortAddress>().unwrap(), a, "{s}");
        }
        for bad in
            ["", "tcp:host", "tcp::4001", "tcp:host:99999", "sim:azimth=3", "sim:seed=1,seed=2"]
        {
            assert!(bad.parse::<PortAddress>().is_err(), "{bad}");
        }
        let a: PortAddress = "sim:seed=3".parse().unwrap();
        let l = crate::site::Latitude::from_deg(55.7).ok();
        assert_eq!(a.clone().at_latitude(l).scenario().unwrap().lat, Some(55.7));
        assert_eq!(a.clone().at_latitude(None).scenario().unwrap().lat, None);
        let b: PortAddress = "sim:lat=20".parse().unwrap();
        assert_eq!(b.at_latitude(l).scenario().unwrap().lat, Some(20.0));
    }
}
