//! The standalone simulated unit: the same firmware behind a real pseudo-terminal
//! or a TCP port, on a real-time clock (or a speed factor), so the host's serial and
//! TCP code is exercised exactly as with hardware.

use crate::sim::line::ReplyQueue;
use std::io::{self, Read, Write};
use std::net::TcpListener;
use std::time::{Duration, Instant};

use super::line::LineFaults;
use super::{Scenario, SimUnit};

/// Why a standalone unit stopped serving.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// It could not start or its stream failed.
    #[error("{0}")]
    Failed(String),
    /// A stop was requested (SIGINT, SIGTERM, SIGHUP).
    #[error("the simulated unit was stopped")]
    Stopped,
}

impl From<crate::error::InputError> for ServeError {
    fn from(e: crate::error::InputError) -> ServeError {
        ServeError::Failed(e.0)
    }
}

impl From<String> for ServeError {
    fn from(e: String) -> ServeError {
        ServeError::Failed(e)
    }
}

/// The stop flag, seen inside a stream's loop.
#[derive(Debug, thiserror::Error)]
#[error("stopped")]
struct Stop;

fn is_stop(e: &io::Error) -> bool {
    e.get_ref().is_some_and(|e| e.is::<Stop>())
}

/// Serve one byte stream until it closes (TCP), a stop is requested, or forever
/// (pty). `between` runs once a loop (a TCP server turns other hosts away there).
fn serve_stream<S: Read + Write>(
    unit: &mut SimUnit,
    line: &mut LineFaults,
    start: Instant,
    speed: f64,
    baud: u32,
    io: &mut S,
    between: &mut dyn FnMut(),
) -> io::Result<()> {
    let mut queue = ReplyQueue::default();
    let mut buf = [0u8; 1024];
    loop {
        if crate::interrupt::requested() {
            return Err(io::Error::other(Stop));
        }
        between();
        let n = match io.read(&mut buf) {
            Ok(0) => return Ok(()),
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                0
            }
            Err(e) => return Err(e),
        };
        let now = (start.elapsed().as_secs_f64() * speed * 1e6) as u64;
        unit.advance_to(now);
        if n > 0 {
            let damaged = line.damage(&buf[..n]);
            let replies = unit.receive(&damaged);
            let busy = unit.take_reply_delay_us();
            queue.schedule(now, replies, busy, line, baud);
        }
        // Reply on time. A blocking read's timeout is rounded to the kernel's tick
        // (4 ms here), far coarser than a reply's few ms of device time, so a reply
        // due within 5 ms of wall time is waited for here rather than in read().
        while let Some(t) = queue.next_due() {
            let now = (start.elapsed().as_secs_f64() * speed * 1e6) as u64;
            if t > now {
                let wait_s = (t - now) as f64 * 1e-6 / speed;
                if wait_s > 0.005 {
                    break;
                }
                std::thread::sleep(Duration::from_secs_f64(wait_s));
                unit.advance_to((start.elapsed().as_secs_f64() * speed * 1e6) as u64);
            }
            let b = queue.pop().expect("a reply is due");
            io.write_all(&b)?;
            io.flush()?;
        }
    }
}

/// A standalone unit needs a real clock (speed > 0); the message says how.
pub fn check_speed(sc: &Scenario) -> Result<f64, crate::error::InputError> {
    if sc.speed > 0.0 {
        Ok(sc.speed)
    } else {
        Err("a standalone simulated unit runs on a real clock: give speed=1 (real time) or a factor such as speed=100".into())
    }
}

/// Open a pseudo-terminal, call `ready` with the device path for `--port`, serve forever.
pub fn serve_pty(
    sc: &Scenario,
    host_lat_deg: f64,
    ready: impl FnOnce(&str),
) -> Result<(), ServeError> {
    let speed = check_speed(sc)?;
    let (mut master, slave) =
        serialport::TTYPort::pair().map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
    let path = serialport::SerialPort::name(&slave).unwrap_or_default();
    serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(1))
        .map_err(|e| e.to_string())?;
    let mut unit = SimUnit::new(sc, host_lat_deg);
    let mut line = LineFaults::new(sc);
    ready(&path);
    // The slave end stays open here so the master never sees a hang-up between
    // host sessions.
    let _slave = slave;
    let start = Instant::now();
    loop {
        match serve_stream(&mut unit, &mut line, start, speed, sc.baud, &mut master, &mut || {}) {
            Ok(()) => {}
            Err(e) if is_stop(&e) => return Err(ServeError::Stopped),
            Err(e) if e.raw_os_error() == Some(5) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(format!("pseudo-terminal: {e}").into()),
        }
    }
}

/// Listen on `addr`, call `ready` with the bound address, serve one connection at
/// a time until a stop is requested. The unit keeps running between connections.
/// A host that connects while another is served is turned away at once (the
/// connection is closed), as a one-port device server does, so it hears "busy"
/// and not silence.
pub fn serve_tcp(
    sc: &Scenario,
    host_lat_deg: f64,
    addr: &str,
    ready: impl FnOnce(&str),
) -> Result<(), ServeError> {
    let speed = check_speed(sc)?;
    let listener = TcpListener::bind(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
    let bound = listener.local_addr().map_err(|e| e.to_string())?.to_string();
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let mut unit = SimUnit::new(sc, host_lat_deg);
    let mut line = LineFaults::new(sc);
    ready(&bound);
    let start = Instant::now();
    loop {
        if crate::interrupt::requested() {
            return Err(ServeError::Stopped);
        }
        let mut s = match listener.accept() {
            Ok((s, _)) => s,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
                continue;
            }
            Err(_) => continue,
        };
        let _ = s.set_nonblocking(false);
        let _ = s.set_nodelay(true);
        let _ = s.set_read_timeout(Some(Duration::from_millis(1)));
        unit.reset_line();
        let mut turn_away = || {
            while let Ok((other, _)) = listener.accept() {
                let _ = other.shutdown(std::net::Shutdown::Both);
            }
        };
        match serve_stream(&mut unit, &mut line, start, speed, sc.baud, &mut s, &mut turn_away) {
            Err(e) if is_stop(&e) => return Err(ServeError::Stopped),
            _ => {}
        }
    }
}
