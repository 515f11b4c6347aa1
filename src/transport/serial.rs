//! Serial ports through the `serialport` crate (8N1). RS-485 direction control is
//! the adapter's (automatic send-data control) or, with `--rs485`, the kernel's
//! RS-485 mode, which this module sets (`docs/protocol.md` §1.1).

use std::io::{self, Read, Write};
use std::time::Duration;

use super::{Line, OpenError};

/// A serial port (a [`Line`]; [`super::Wired`] makes it a transport).
pub struct SerialLine {
    port: Box<dyn serialport::SerialPort>,
    path: String,
    baud: u32,
}

impl SerialLine {
    /// Open `path` at the options' baud rate, 8N1, no flow control; in the kernel's
    /// RS-485 mode if asked.
    pub fn open(path: &str, opts: &super::OpenOptions) -> Result<SerialLine, OpenError> {
        let builder = serialport::new(path, opts.baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10));
        let serial_err = |source| OpenError::Serial { path: path.to_string(), source };
        let port: Box<dyn serialport::SerialPort> = if opts.rs485 {
            #[cfg(target_os = "linux")]
            {
                let native = builder.open_native().map_err(serial_err)?;
                rs485::enable(&native)
                    .map_err(|e| OpenError::Rs485 { path: path.to_string(), why: e.to_string() })?;
                Box::new(native)
            }
            #[cfg(not(target_os = "linux"))]
            {
                return Err(OpenError::Rs485 {
                    path: path.to_string(),
                    why: "only Linux has it".into(),
                });
            }
        } else {
            builder.open().map_err(serial_err)?
        };
        let _ = port.clear(serialport::ClearBuffer::All);
        Ok(SerialLine { port, path: path.to_string(), baud: opts.baud })
    }
}

impl Line for SerialLine {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn read_within(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.port.set_timeout(timeout)?;
        self.port.read(buf)
    }

    fn baud(&self) -> u32 {
        self.baud
    }

    fn describe(&self) -> String {
        format!("serial {} {} 8N1", self.path, self.baud)
    }
}

/// The kernel's RS-485 mode (`Documentation/driver-api/serial/serial-rs485.rst`):
/// RTS high while sending, low after, so the transceiver's driver is on exactly
/// while the host talks.
#[cfg(target_os = "linux")]
mod rs485 {
    use std::os::fd::AsRawFd;

    /// `struct serial_rs485` of `<linux/serial.h>` (32 bytes).
    #[repr(C)]
    #[derive(Default)]
    struct SerialRs485 {
        flags: u32,
        delay_rts_before_send: u32,
        delay_rts_after_send: u32,
        padding: [u32; 5],
    }

    const SER_RS485_ENABLED: u32 = 1 << 0;
    const SER_RS485_RTS_ON_SEND: u32 = 1 << 1;

    /// Set the mode on `port`; the kernel's error if the UART (or a pty) has none.
    pub fn enable(port: &impl AsRawFd) -> std::io::Result<()> {
        let conf =
            SerialRs485 { flags: SER_RS485_ENABLED | SER_RS485_RTS_ON_SEND, ..Default::default() };
        // SAFETY: TIOCSRS485 reads one `struct serial_rs485` from the pointer, which
        // points at a live, properly laid out value for the duration of the call.
        let r = unsafe { libc::ioctl(port.as_raw_fd(), libc::TIOCSRS485 as _, &conf) };
        if r == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
}
