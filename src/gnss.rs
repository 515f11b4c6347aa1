//! Latitude from a GNSS receiver: NMEA 0183 GGA and RMC through the `nmea` crate.
//!
//! A fix is accepted from a GGA sentence with a valid checksum, fix quality GPS,
//! DGPS, PPS, RTK or float RTK (not invalid, estimated, manual or simulated), at
//! least [`FixPolicy::min_satellites`] satellites and HDOP at most
//! [`FixPolicy::max_hdop`]. RMC sentences with status V (no fix) are counted as such;
//! every other rejected sentence is counted by reason and reported.

use std::io::Read;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// What makes a fix good enough.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixPolicy {
    /// Fewest satellites.
    pub min_satellites: u32,
    /// Largest HDOP.
    pub max_hdop: f64,
}

impl Default for FixPolicy {
    fn default() -> Self {
        FixPolicy { min_satellites: 4, max_hdop: 5.0 }
    }
}

/// A position from the receiver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fix {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Height above mean sea level, m.
    pub height_m: Option<f64>,
    /// Fix quality name.
    pub quality: String,
    /// Satellites used.
    pub satellites: Option<u32>,
    /// Horizontal dilution of precision.
    pub hdop: Option<f64>,
    /// 1σ of the latitude, arcsec: HDOP × 2.5 m (a typical single-frequency user
    /// range error), over 30.87 m per arcsec.
    pub lat_sigma_arcsec: f64,
    /// Where it came from (port) and the sentence.
    pub source: String,
}

/// The verdict on one line.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// A fix that meets the policy.
    Fix(Fix),
    /// A sentence that gives no usable fix, and why.
    Rejected(String),
}

/// Judge one NMEA line; `None` for blank lines and sentences other than GGA/RMC.
pub fn judge(line: &str, policy: &FixPolicy, source: &str) -> Option<Verdict> {
    let line = line.trim();
    if line.is_empty() {
        return None;
    }
    let kind = line.get(3..6).unwrap_or("");
    if !(line.starts_with('$') && (kind == "GGA" || kind == "RMC")) {
        return None;
    }
    let parsed = match nmea::parse_str(line) {
        Ok(p) => p,
        Err(e) => return Some(Verdict::Rejected(format!("unreadable {kind}: {e}"))),
    };
    match parsed {
        nmea::ParseResult::GGA(g) => {
            use nmea::sentences::FixType;
            let quality = match g.fix_type {
                Some(FixType::Gps) => "gps",
                Some(FixType::DGps) => "dgps",
                Some(FixType::Pps) => "pps",
                Some(FixType::Rtk) => "rtk",
                Some(FixType::FloatRtk) => "float_rtk",
                Some(FixType::Invalid) | None => {
                    return Some(Verdict::Rejected("GGA: no fix".into()))
                }
                Some(other) => {
                    return Some(Verdict::Rejected(format!(
                        "GGA: fix type {other:?} is not a measurement"
                    )))
                }
            };
            let (Some(lat), Some(lon)) = (g.latitude, g.longitude) else {
                return Some(Verdict::Rejected("GGA: no position".into()));
            };
            let sats = g.fix_satellites;
            if sats.unwrap_or(0) < policy.min_satellites {
                return Some(Verdict::Rejected(format!(
                    "GGA: {} satellites (need {})",
                    sats.map(|s| s.to_string()).unwrap_or_else(|| "no count of".into()),
                    policy.min_satellites
                )));
            }
            // The receiver's decimal as it sent it (an f32 widened would print
            // 0.89999997 for 0.9).
            let dec = |x: f32| format!("{x}").parse::<f64>().unwrap_or(x as f64);
            let hdop = g.hdop.map(dec);
            match hdop {
                Some(h) if h <= policy.max_hdop => {}
                _ => {
                    return Some(Verdict::Rejected(format!(
                        "GGA: HDOP {} (need ≤ {})",
                        hdop.map(|h| h.to_string()).unwrap_or_else(|| "missing".into()),
                        policy.max_hdop
                    )))
                }
            }
            let h = hdop.unwrap_or(policy.max_hdop);
            Some(Verdict::Fix(Fix {
                lat_deg: lat,
                lon_deg: lon,
                height_m: g.altitude.map(dec),
                quality: quality.into(),
                satellites: sats,
                hdop,
                lat_sigma_arcsec: (h * 2.5 / 30.87).max(0.01),
                source: format!("{source}: {line}"),
            }))
        }
        nmea::ParseResult::RMC(r) => match r.status_of_fix {
            nmea::sentences::rmc::RmcStatusOfFix::Invalid => {
                Some(Verdict::Rejected("RMC: status V (no fix)".into()))
            }
            // RMC carries no quality figures; the fix is taken from GGA.
            _ => None,
        },
        _ => None,
    }
}

/// Why no fix was had.
#[derive(Debug, thiserror::Error)]
pub enum GnssError {
    /// Reading the receiver failed.
    #[error("GNSS receiver {source_name}: {msg}")]
    Io {
        /// Port.
        source_name: String,
        /// Message.
        msg: String,
    },
    /// A stop was requested (Ctrl-C, SIGTERM, SIGHUP) while waiting for a fix.
    #[error("GNSS receiver {source_name}: interrupted while waiting for a fix")]
    Interrupted {
        /// Port.
        source_name: String,
    },
    /// No sentence met the policy in time.
    #[error("GNSS receiver {source_name}: no fix of the required quality {} ({lines} lines; rejected: {rejected})", if *.ended { "before its data ended".to_string() } else { format!("in {waited_s:.0} s") })]
    NoFix {
        /// Port.
        source_name: String,
        /// Wait, s.
        waited_s: f64,
        /// The source had no more data (a log read to its end) before the wait was up.
        ended: bool,
        /// Lines read.
        lines: usize,
        /// Rejections by reason.
        rejected: String,
    },
}

impl GnssError {
    /// Its class: a stop, or the receiver's failure (as the unit's).
    pub fn class(&self) -> crate::error::Class {
        match self {
            GnssError::Interrupted { .. } => crate::error::Class::Interrupted,
            _ => crate::error::Class::Unit,
        }
    }
}

/// Longest NMEA line kept, bytes (the standard's is 82; some receivers send more).
pub const MAX_LINE: usize = 1024;

/// Read sentences until a fix meets the policy, the stream ends, or `timeout`
/// passes. The deadline holds while bytes arrive (a receiver that never ends a
/// line cannot hold the survey); lines end in CR, LF or CRLF; a sentence split by a
/// read timeout is kept and completed; an overlong line is dropped, bounded.
pub fn wait_for_fix(
    r: &mut dyn Read,
    source: &str,
    policy: &FixPolicy,
    timeout: Duration,
) -> Result<Fix, GnssError> {
    let start = Instant::now();
    let mut lines = 0usize;
    let mut rejected: Vec<(String, usize)> = vec![];
    let mut reject = |why: String| match rejected.iter_mut().find(|(w, _)| *w == why) {
        Some((_, n)) => *n += 1,
        None => rejected.push((why, 1)),
    };
    let mut line: Vec<u8> = Vec::with_capacity(128);
    let mut overlong = false;
    let mut gga_seen = false;
    // One byte at a time (the receivers are buffered): a fix ends the read at its
    // line's end, and what follows stays in the reader for the next station.
    let mut chunk = [0u8; 1];
    let mut ended = false;
    'read: while start.elapsed() < timeout {
        // A stop request ends the wait (a live receiver's reads time out every
        // 200 ms, so it is seen at once; a file's reader ends its own waits).
        if crate::interrupt::requested() {
            return Err(GnssError::Interrupted { source_name: source.into() });
        }
        let n = match r.read(&mut chunk) {
            Ok(0) => {
                ended = true;
                break;
            }
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                continue
            }
            Err(_) if crate::interrupt::requested() => {
                return Err(GnssError::Interrupted { source_name: source.into() })
            }
            Err(e) => return Err(GnssError::Io { source_name: source.into(), msg: e.to_string() }),
        };
        for &b in &chunk[..n] {
            if b != b'\n' && b != b'\r' {
                if line.len() < MAX_LINE {
                    line.push(b);
                } else {
                    overlong = true;
                }
                continue;
            }
            if overlong {
                reject(format!("line longer than {MAX_LINE} bytes"));
                lines += 1;
            } else if !line.is_empty() {
                lines += 1;
                // A sentence may follow other bytes on its line (a binary protocol
                // interleaved, a receiver's boot noise): it starts at its `$`.
                let from = line.iter().position(|&b| b == b'$').unwrap_or(0);
                let body = &line[from..];
                if body.get(3..6) == Some(b"GGA") {
                    gga_seen = true;
                }
                match std::str::from_utf8(body) {
                    Err(_) => reject("not text".into()),
                    Ok(text) => match judge(text, policy, source) {
                        Some(Verdict::Fix(f)) => return Ok(f),
                        Some(Verdict::Rejected(why)) => {
                            tracing::debug!(%why, "GNSS sentence rejected");
                            reject(why);
                        }
                        None => {}
                    },
                }
            }
            line.clear();
            overlong = false;
            if start.elapsed() >= timeout {
                break 'read;
            }
        }
    }
    if !line.is_empty() || overlong {
        reject("an unfinished line at the end".into());
    }
    let mut rej: Vec<String> = rejected.iter().map(|(w, n)| format!("{n}× {w}")).collect();
    if !gga_seen {
        rej.push(
            "no GGA sentence seen (the fix, its quality and satellites come from GGA: enable it on the receiver; RMC alone is not enough)"
                .into(),
        );
    }
    Err(GnssError::NoFix {
        source_name: source.into(),
        waited_s: start.elapsed().as_secs_f64(),
        ended,
        lines,
        rejected: if rej.is_empty() { "none".into() } else { rej.join("; ") },
    })
}

/// Where the GNSS receiver is: the unit's own address scheme
/// ([`crate::transport::PortAddress`]: a serial port, `serial:PATH` or
/// `tcp:HOST:PORT`, an NMEA stream over TCP), and `file:PATH` for a log or a pipe.
#[derive(Debug, Clone, PartialEq)]
pub enum ReceiverAddress {
    /// A serial port.
    Serial(String),
    /// `tcp:HOST:PORT`: a receiver's (or a bridge's) NMEA stream over TCP.
    Tcp(String),
    /// `file:PATH`: a log, or a pipe (`gpspipe -r | …`).
    File(std::path::PathBuf),
}

impl std::str::FromStr for ReceiverAddress {
    type Err = crate::transport::OpenError;

    fn from_str(s: &str) -> Result<ReceiverAddress, Self::Err> {
        use crate::transport::{OpenError, PortAddress};
        if let Some(path) = s.trim().strip_prefix("file:") {
            return Ok(ReceiverAddress::File(path.into()));
        }
        match s.parse::<PortAddress>()? {
            PortAddress::Serial(p) => Ok(ReceiverAddress::Serial(p)),
            PortAddress::Tcp(a) => Ok(ReceiverAddress::Tcp(a)),
            other => Err(OpenError::Address(format!(
                "`{other}` is no GNSS receiver: give a serial port, tcp:HOST:PORT or file:PATH"
            ))),
        }
    }
}

impl std::fmt::Display for ReceiverAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReceiverAddress::Serial(p) => write!(f, "{p}"),
            ReceiverAddress::Tcp(a) => write!(f, "tcp:{a}"),
            ReceiverAddress::File(p) => write!(f, "file:{}", p.display()),
        }
    }
}

impl ReceiverAddress {
    /// Whether it is a stream read once to its end (a log or a pipe), kept open
    /// from station to station; a port is opened anew for each fix.
    pub fn is_stream(&self) -> bool {
        matches!(self, ReceiverAddress::File(_))
    }

    /// Open it: a serial port at `baud`, a TCP stream, a log or a pipe (read in
    /// waits a signal ends).
    pub fn open(&self, baud: u32) -> Result<Box<dyn Read>, GnssError> {
        let err = |msg: String| GnssError::Io { source_name: self.to_string(), msg };
        Ok(match self {
            ReceiverAddress::File(path) => {
                let f = crate::files::open(path, crate::files::Accept::RegularOrPipe)
                    .map_err(|e| err(e.to_string()))?;
                Box::new(std::io::BufReader::new(f))
            }
            ReceiverAddress::Serial(p) => {
                let port = serialport::new(p, baud)
                    .timeout(Duration::from_millis(200))
                    .open()
                    .map_err(|e| err(format!("cannot open: {e}")))?;
                Box::new(std::io::BufReader::new(port))
            }
            ReceiverAddress::Tcp(a) => {
                let s = crate::transport::tcp::connect(a)
                    .map_err(|e| err(format!("cannot connect: {e}")))?;
                s.set_read_timeout(Some(Duration::from_millis(200)))
                    .map_err(|e| err(e.to_string()))?;
                Box::new(std::io::BufReader::new(s))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_checksum(body: &str) -> String {
        let c = body.bytes().fold(0u8, |a, b| a ^ b);
        format!("${body}*{c:02X}")
    }

    #[test]
    fn a_receiver_is_addressed_as_the_unit_is_and_read_over_tcp() {
        let a = |s: &str| s.parse::<ReceiverAddress>();
        assert_eq!(a("/dev/ttyUSB1").unwrap(), ReceiverAddress::Serial("/dev/ttyUSB1".into()));
        assert_eq!(a("serial:/dev/ttyS0").unwrap(), ReceiverAddress::Serial("/dev/ttyS0".into()));
        assert_eq!(a("file:log.nmea").unwrap(), ReceiverAddress::File("log.nmea".into()));
        assert!(a("tcp:host").is_err() && a("").is_err());
        assert!(a("replay:x.capture").unwrap_err().to_string().contains("no GNSS receiver"));
        // A receiver's NMEA stream over TCP: a fix is read from it.
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = a(&format!("tcp:{}", l.local_addr().unwrap())).unwrap();
        assert_eq!(addr.to_string(), format!("tcp:{}", l.local_addr().unwrap()));
        let server = std::thread::spawn(move || {
            use std::io::Write;
            let (mut s, _) = l.accept().unwrap();
            let gga = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47";
            s.write_all(format!("{gga}\r\n").as_bytes()).unwrap();
            std::thread::sleep(Duration::from_millis(300));
        });
        let mut r = addr.open(4800).unwrap();
        let f =
            wait_for_fix(r.as_mut(), "t", &FixPolicy::default(), Duration::from_secs(5)).unwrap();
        assert!((f.lat_deg - 48.1173).abs() < 1e-4);
        assert!(!addr.is_stream());
        server.join().unwrap();
    }

    #[test]
    fn sentences_as_receivers_send_them() {
        let p = FixPolicy::default();
        // The NMEA reference GGA (checksum as published).
        let good = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47";
        match judge(good, &p, "test") {
            Some(Verdict::Fix(f)) => {
                assert!(
                    (f.lat_deg - 48.1173).abs() < 1e-4 && (f.lon_deg - 11.516_667).abs() < 1e-5
                );
                assert_eq!((f.quality.as_str(), f.satellites), ("gps", Some(8)));
                assert!((f.lat_sigma_arcsec - 0.9 * 2.5 / 30.87).abs() < 1e-6);
            }
            v => panic!("{v:?}"),
        }
        // A multi-constellation talker, southern and western, DGPS.
        let gn = with_checksum(
            "GNGGA,091530.00,3352.1234,S,15112.5678,W,2,12,0.7,12.0,M,-3.1,M,1.0,0001",
        );
        assert!(
            matches!(judge(&gn, &p, "t"), Some(Verdict::Fix(f)) if f.lat_deg < 0.0 && f.lon_deg < 0.0)
        );
        // No fix; empty fields (a receiver at power-up); too few satellites; high HDOP.
        for (s, why) in [
            (with_checksum("GPGGA,123519,4807.038,N,01131.000,E,0,00,,,M,,M,,"), "no fix"),
            (with_checksum("GPGGA,,,,,,0,,,,,,,,"), "no fix"),
            (
                with_checksum("GPGGA,123519,4807.038,N,01131.000,E,1,03,0.9,545.4,M,46.9,M,,"),
                "satellites",
            ),
            (
                with_checksum("GPGGA,123519,4807.038,N,01131.000,E,1,08,9.9,545.4,M,46.9,M,,"),
                "HDOP",
            ),
            (
                with_checksum("GPGGA,123519,4807.038,N,01131.000,E,6,08,0.9,545.4,M,46.9,M,,"),
                "not a measurement",
            ),
            (
                "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*48".to_string(),
                "unreadable",
            ),
            (with_checksum("GPRMC,123519,V,4807.038,N,01131.000,E,,,230394,003.1,W"), "status V"),
        ] {
            match judge(&s, &p, "t") {
                Some(Verdict::Rejected(r)) => assert!(r.contains(why), "{s}: {r}"),
                v => panic!("{s}: {v:?}"),
            }
        }
        assert_eq!(
            judge("$GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00*74", &p, "t"),
            None
        );
        assert_eq!(judge("", &p, "t"), None);
    }

    #[test]
    fn waits_for_the_first_good_fix_and_reports_the_rest() {
        let log = format!(
            "{}\n{}\ngarbage\n{}\n",
            with_checksum("GPGGA,,,,,,0,,,,,,,,"),
            "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*00",
            "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
        );
        let f =
            wait_for_fix(&mut log.as_bytes(), "log", &FixPolicy::default(), Duration::from_secs(1))
                .unwrap();
        assert_eq!(f.satellites, Some(8));
        let bad = with_checksum("GPGGA,,,,,,0,,,,,,,,") + "\n";
        let e =
            wait_for_fix(&mut bad.as_bytes(), "log", &FixPolicy::default(), Duration::from_secs(1))
                .unwrap_err();
        assert!(e.to_string().contains("1× GGA: no fix"), "{e}");
        // A log read to its end says so, not "in 0 s".
        assert!(e.to_string().contains("before its data ended"), "{e}");
    }

    #[test]
    fn a_sentence_after_binary_bytes_rmc_alone_and_hdop_as_sent() {
        let p = FixPolicy::default();
        let good = with_checksum("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
        // Binary (not UTF-8) bytes before the `$` on the same line.
        let mut log = vec![0xB5, 0x62, 0x01, 0xFF, 0x80];
        log.extend(good.as_bytes());
        log.extend(b"\r\n");
        let f = wait_for_fix(&mut log.as_slice(), "t", &p, Duration::from_secs(1)).unwrap();
        assert_eq!(f.hdop, Some(0.9), "the receiver's decimal, not an f32 widened");
        assert_eq!(f.height_m, Some(545.4));
        // Only RMC: the error says that GGA is missing.
        let rmc = with_checksum("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W")
            + "\r\n";
        let e = wait_for_fix(&mut rmc.as_bytes(), "t", &p, Duration::from_secs(1)).unwrap_err();
        assert!(e.to_string().contains("no GGA sentence seen"), "{e}");
        // Binary lines are counted once per kind.
        let bin = [0xB5u8, 0x62, 0xFF, b'\n', 0xB5, 0x62, 0xFE, b'\n', 0xC0, b'\n'];
        let e = wait_for_fix(&mut bin.as_slice(), "t", &p, Duration::from_secs(1)).unwrap_err();
        assert!(e.to_string().contains("3× not text"), "{e}");
    }

    /// A reader that gives its bytes in the chunks given, with a read timeout (and
    /// a pause of `pause`) between chunks, as a slow serial receiver does.
    struct Slow {
        chunks: Vec<Vec<u8>>,
        pause: Duration,
        endless: Option<u8>,
    }

    impl Read for Slow {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if let Some(b) = self.endless {
                buf.fill(b);
                return Ok(buf.len());
            }
            if self.chunks.is_empty() {
                return Ok(0);
            }
            if self.chunks[0].is_empty() {
                std::thread::sleep(self.pause);
                self.chunks.remove(0);
                return Err(std::io::ErrorKind::TimedOut.into());
            }
            // The pause comes with a chunk's first bytes; the rest of a chunk is
            // there at once, as a serial driver's buffer holds it.
            let n = buf.len().min(self.chunks[0].len());
            buf[..n].copy_from_slice(&self.chunks[0][..n]);
            self.chunks[0].drain(..n);
            if self.chunks[0].is_empty() {
                self.chunks.remove(0);
            }
            Ok(n)
        }
    }

    #[test]
    fn cr_only_crlf_and_split_sentences_give_a_fix() {
        let good = with_checksum("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
        let p = FixPolicy::default();
        for end in ["\r", "\n", "\r\n"] {
            let log = format!("{good}{end}");
            let f = wait_for_fix(&mut log.as_bytes(), "t", &p, Duration::from_secs(1)).unwrap();
            assert!((f.lat_deg - 48.1173).abs() < 1e-4, "{end:?}");
        }
        // Split in two by a read timeout of 300 ms: kept across it.
        let (a, b) = good.split_at(20);
        let mut r = Slow {
            chunks: vec![a.as_bytes().to_vec(), vec![], format!("{b}\r\n").into_bytes()],
            pause: Duration::from_millis(300),
            endless: None,
        };
        assert!(wait_for_fix(&mut r, "t", &p, Duration::from_secs(5)).is_ok());
    }

    #[test]
    fn endless_bytes_without_a_line_end_stop_at_the_deadline() {
        let p = FixPolicy::default();
        for b in [b'x', 0u8] {
            let mut r = Slow { chunks: vec![], pause: Duration::ZERO, endless: Some(b) };
            let t = Instant::now();
            let e = wait_for_fix(&mut r, "t", &p, Duration::from_millis(300)).unwrap_err();
            assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
            assert!(e.to_string().contains("unfinished line"), "{e}");
        }
        // Binary junk is one reason, counted, not one entry per line.
        let junk = b"\xff\xfe\n\xff\n\xfe\xfe\n".to_vec();
        let e = wait_for_fix(&mut junk.as_slice(), "t", &p, Duration::from_secs(1)).unwrap_err();
        assert!(e.to_string().contains("3× not text"), "{e}");
    }
}
