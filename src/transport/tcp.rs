//! TCP, for RS-485 device servers (raw TCP socket mode) and the standalone
//! simulated unit's `--tcp`.

use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use super::{Line, OpenError};

/// A TCP connection to a device server (a [`Line`]; [`super::Wired`] makes it a
/// transport).
pub struct TcpLine {
    stream: TcpStream,
    addr: String,
}

/// Connect to `HOST:PORT`: its first address, within 5 s (the unit's device server
/// and a GNSS receiver's NMEA stream alike).
pub(crate) fn connect(addr: &str) -> io::Result<TcpStream> {
    let sa = addr
        .to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "no address"))?;
    TcpStream::connect_timeout(&sa, Duration::from_secs(5))
}

impl TcpLine {
    /// Connect to `HOST:PORT` (5 s timeout).
    pub fn connect(addr: &str) -> Result<TcpLine, OpenError> {
        let err = |source| OpenError::Tcp { addr: addr.to_string(), source };
        let stream = connect(addr).map_err(err)?;
        stream.set_nodelay(true).map_err(err)?;
        Ok(TcpLine { stream, addr: addr.to_string() })
    }
}

impl Line for TcpLine {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.stream.write_all(bytes)
    }

    fn read_within(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.stream.set_read_timeout(Some(timeout))?;
        match self.stream.read(buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the device server closed the connection: it may be busy with another host (it serves one at a time), or not running",
            )),
            r => r,
        }
    }

    fn describe(&self) -> String {
        format!("tcp {}", self.addr)
    }
}
