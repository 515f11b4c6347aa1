//! The bearing handed on as NMEA 0183 (`--nmea-out`): `$HEHDT`, the true heading,
//! and `$PGYCA`, a proprietary sentence with pitch, roll, the azimuth's 1σ and
//! p90, the latitude used and a quality flag (`docs/output.md`, "NMEA 0183").
//!
//! ```
//! use gyrocompass::nmea_out::{checksum, sentence};
//! let s = sentence("HEHDT", &["274.070", "T"]);
//! assert_eq!(s, format!("$HEHDT,274.070,T*{:02X}\r\n", checksum("HEHDT,274.070,T")));
//! ```

use std::io::Write;

use crate::report::Measurement;

/// The talker of the heading: `HE`, NMEA 0183's "heading, north seeking gyro".
pub const TALKER: &str = "HE";

/// The proprietary sentence's address: `P`, the maker mnemonic `GYC` (not a
/// registered NMEA manufacturer code: this program's), sentence `A` (attitude).
pub const PROPRIETARY: &str = "PGYCA";

/// NMEA 0183's baud rate, the default of a serial target.
pub const DEFAULT_BAUD: u32 = 4800;

/// The longest sentence NMEA 0183 allows, `$` to `<LF>` included.
pub const MAX_SENTENCE: usize = 82;

/// Where the sentences go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A serial port at a baud rate (`serial:PATH[:BAUD]`, or a character device's path).
    Serial {
        /// The port's path.
        path: String,
        /// Its baud rate.
        baud: u32,
    },
    /// A UDP datagram per sentence to `HOST:PORT` (`udp:HOST:PORT`).
    Udp(String),
    /// Lines appended to a file (`file:PATH`, or any other path).
    File(std::path::PathBuf),
}

impl std::str::FromStr for Target {
    type Err = crate::error::InputError;
    fn from_str(s: &str) -> Result<Target, Self::Err> {
        let bad = |why: &str| -> crate::error::InputError {
            format!("`{s}`: {why}; give serial:PATH[:BAUD] (e.g. serial:/dev/ttyUSB1:4800), udp:HOST:PORT or file:PATH").into()
        };
        if let Some(rest) = s.strip_prefix("udp:") {
            let ok = rest
                .rsplit_once(':')
                .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok_and(|p| p > 0));
            return if ok { Ok(Target::Udp(rest.to_string())) } else { Err(bad("not HOST:PORT")) };
        }
        if let Some(rest) = s.strip_prefix("serial:") {
            let (path, baud) = match rest.rsplit_once(':') {
                Some((p, b)) if b.bytes().all(|c| c.is_ascii_digit()) && !b.is_empty() => {
                    (p, b.parse::<u32>().map_err(|_| bad("the baud rate is not a number"))?)
                }
                _ => (rest, DEFAULT_BAUD),
            };
            if path.is_empty() {
                return Err(bad("no port"));
            }
            if !(300..=4_000_000).contains(&baud) {
                return Err(bad("the baud rate is not 300–4000000"));
            }
            return Ok(Target::Serial { path: path.to_string(), baud });
        }
        let path = s.strip_prefix("file:").unwrap_or(s);
        if path.is_empty() {
            return Err(bad("no path"));
        }
        // A bare path to a character device is a serial port (at 4800 baud).
        #[cfg(unix)]
        if !s.starts_with("file:") {
            use std::os::unix::fs::FileTypeExt;
            if std::fs::metadata(path).is_ok_and(|m| m.file_type().is_char_device()) {
                return Ok(Target::Serial { path: path.to_string(), baud: DEFAULT_BAUD });
            }
        }
        Ok(Target::File(path.into()))
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
            Target::Udp(a) => write!(f, "udp:{a}"),
            Target::File(p) => write!(f, "file:{}", p.display()),
        }
    }
}

/// The XOR of every byte between `$` and `*`.
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |c, b| c ^ b)
}

/// `$ADDRESS,FIELD,…*hh<CR><LF>`.
pub fn sentence(address: &str, fields: &[&str]) -> String {
    let mut body = address.to_string();
    for f in fields {
        body.push(',');
        body.push_str(f);
    }
    format!("${body}*{:02X}\r\n", checksum(&body))
}

/// The quality flag of `$PGYCA`: `A` (every self-check passed, no warning) or
/// `W` (a result with warnings the crew must read, such as a target not reached).
/// A refused measurement sends nothing.
pub fn quality(m: &Measurement) -> &'static str {
    if m.warnings.is_empty() {
        "A"
    } else {
        "W"
    }
}

/// The sentences of a result: `$HEHDT` and `$PGYCA`.
pub fn sentences(m: &Measurement) -> Vec<String> {
    let f3 = |x: f64| format!("{x:.3}");
    let f4 = |x: f64| format!("{x:.4}");
    vec![
        sentence(&format!("{TALKER}HDT"), &[&f3(m.azimuth.deg), "T"]),
        sentence(
            PROPRIETARY,
            &[
                &f4(m.pitch.deg),
                &f4(m.roll.deg),
                &f4(m.azimuth.sigma_deg),
                &f4(m.azimuth.p90_deg.unwrap_or(f64::NAN)),
                &f4(m.latitude_deg),
                quality(m),
            ],
        ),
    ]
}

/// Send the sentences. Each target is opened for the send and closed after it: a
/// serial port with a 1-s write timeout, a UDP socket on an ephemeral port, a
/// file appended to (created if missing, never a FIFO or a device). The error
/// says what failed; the caller warns and carries on.
pub fn send(target: &Target, lines: &[String]) -> Result<(), String> {
    let all: String = lines.concat();
    match target {
        Target::Serial { path, baud } => {
            let mut p = serialport::new(path, *baud)
                .timeout(std::time::Duration::from_secs(1))
                .open()
                .map_err(|e| format!("{target}: {e}"))?;
            p.write_all(all.as_bytes())
                .and_then(|_| p.flush())
                .map_err(|e| format!("{target}: {e}"))
        }
        Target::Udp(addr) => {
            use std::net::ToSocketAddrs;
            let to = addr
                .to_socket_addrs()
                .map_err(|e| format!("{target}: {e}"))?
                .next()
                .ok_or_else(|| format!("{target}: the host has no address"))?;
            let bind = if to.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
            let sock = std::net::UdpSocket::bind(bind).map_err(|e| format!("{target}: {e}"))?;
            for l in lines {
                sock.send_to(l.as_bytes(), to).map_err(|e| format!("{target}: {e}"))?;
            }
            Ok(())
        }
        Target::File(path) => {
            let mut f = open_append(path).map_err(|e| format!("{target}: {e}"))?;
            f.write_all(all.as_bytes())
                .and_then(|_| f.sync_data())
                .map_err(|e| format!("{target}: {e}"))
        }
    }
}

/// A regular file opened to append (created if missing), without blocking on a FIFO.
fn open_append(path: &std::path::Path) -> std::io::Result<std::fs::File> {
    let mut o = std::fs::OpenOptions::new();
    o.create(true).append(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.custom_flags(libc::O_NONBLOCK);
    }
    let f = o.open(path)?;
    if !f.metadata()?.is_file() {
        return Err(std::io::Error::other("not a regular file (sentences are appended to a file)"));
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_read_as_documented_and_bad_ones_are_refused() {
        assert_eq!(
            "udp:127.0.0.1:10110".parse::<Target>().unwrap(),
            Target::Udp("127.0.0.1:10110".into())
        );
        assert_eq!(
            "serial:/dev/ttyUSB1:9600".parse::<Target>().unwrap(),
            Target::Serial { path: "/dev/ttyUSB1".into(), baud: 9600 }
        );
        assert_eq!(
            "serial:/dev/ttyUSB1".parse::<Target>().unwrap(),
            Target::Serial { path: "/dev/ttyUSB1".into(), baud: 4800 }
        );
        assert_eq!("file:out.nmea".parse::<Target>().unwrap(), Target::File("out.nmea".into()));
        assert_eq!("out.nmea".parse::<Target>().unwrap(), Target::File("out.nmea".into()));
        assert!(matches!("/dev/null".parse::<Target>().unwrap(), Target::Serial { .. }));
        for bad in
            ["udp:localhost", "udp::10110", "udp:h:0", "serial:", "serial:/dev/x:12", "file:", ""]
        {
            assert!(bad.parse::<Target>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_sentence_has_its_checksum_and_line_end_and_fits_82_characters() {
        // The NMEA 0183 standard's own example of HDT, from gpsd's documentation.
        assert_eq!(sentence("HEHDT", &["341.8", "T"]), "$HEHDT,341.8,T*21\r\n");
        let long = sentence(
            PROPRIETARY,
            &["-10.0000", "-10.0000", "180.0000", "180.0000", "-80.0000", "W"],
        );
        assert!(long.len() <= MAX_SENTENCE, "{}", long.len());
    }
}
