//! TCP, for RS-485 device servers (raw TCP socket mode) and the standalone
//! simulated unit's `--tcp`.

use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use super::{OpenError, Transport};

/// A TCP connection to a device server.
pub struct TcpTransport {
    stream: TcpStream,
    addr: String,
    wall: super::WallClock,
}

impl TcpTransport {
    /// Connect to `HOST:PORT` (5 s timeout).
    pub fn connect(addr: &str, device_speed: f64) -> Result<TcpTransport, OpenError> {
        let err = |source| OpenError::Tcp { addr: addr.to_string(), source };
        let sa = addr
            .to_socket_addrs()
            .map_err(err)?
            .next()
            .ok_or_else(|| err(io::Error::new(io::ErrorKind::NotFound, "no address")))?;
        let stream = TcpStream::connect_timeout(&sa, Duration::from_secs(5)).map_err(err)?;
        stream.set_nodelay(true).map_err(err)?;
        Ok(TcpTransport {
            stream,
            addr: addr.to_string(),
            wall: super::WallClock::new(device_speed),
        })
    }
}

impl Transport for TcpTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.stream.write_all(bytes)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.stream.set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        match self.stream.read(buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the device server closed the connection: it may be busy with another host (it serves one at a time), or not running",
            )),
            r => {
                let n = super::timeout_is_empty(r)?;
                self.wall.note_rx(n);
                Ok(n)
            }
        }
    }

    fn idle(&mut self, d: Duration) {
        self.wall.idle(d)
    }

    fn set_unit_rate(&mut self, rate: f64) {
        self.wall.set_unit_rate(rate)
    }

    fn turnaround(&mut self) {
        self.wall.turnaround()
    }

    fn rx_clock(&self) -> Option<Duration> {
        self.wall.rx_clock()
    }

    fn clock(&self) -> Duration {
        self.wall.clock()
    }

    fn describe(&self) -> String {
        format!("tcp {}", self.addr)
    }
}
