//! Serial ports through the `serialport` crate (8N1). RS-485 direction control is
//! the adapter's (automatic send-data control) or the kernel's RS-485 mode, set
//! outside this program (`docs/architecture.md`).

use std::io::{self, Read, Write};
use std::time::Duration;

use super::{OpenError, Transport};

/// A serial port.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
    path: String,
    baud: u32,
    wall: super::WallClock,
}

impl SerialTransport {
    /// Open `path` at `baud`, 8N1, no flow control.
    pub fn open(path: &str, baud: u32, device_speed: f64) -> Result<SerialTransport, OpenError> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|source| OpenError::Serial { path: path.to_string(), source })?;
        let _ = port.clear(serialport::ClearBuffer::All);
        Ok(SerialTransport {
            port,
            path: path.to_string(),
            baud,
            wall: super::WallClock::new(device_speed),
        })
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.port.set_timeout(timeout.max(Duration::from_millis(1)))?;
        let n = super::timeout_is_empty(self.port.read(buf))?;
        self.wall.note_rx(n);
        Ok(n)
    }

    fn idle(&mut self, d: Duration) {
        self.wall.idle(d)
    }

    fn turnaround(&mut self) {
        self.wall.turnaround()
    }

    fn baud(&self) -> u32 {
        self.baud
    }

    fn set_unit_rate(&mut self, rate: f64) {
        self.wall.set_unit_rate(rate)
    }

    fn clock(&self) -> Duration {
        self.wall.clock()
    }

    fn describe(&self) -> String {
        format!("serial {} {} 8N1", self.path, self.baud)
    }
}
