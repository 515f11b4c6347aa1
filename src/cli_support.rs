//! What the command line needs beyond argument parsing: exit codes, logging,
//! output formatting, the progress bar, durable appends. Kept in the library so the
//! binary stays one function per subcommand and these pieces are testable.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;

use crate::profile::Profile;
use crate::report::Measurement;
use crate::sequencer::{Phase, Progress};
use crate::solve::Budget;
use crate::units::AngleUnit;

/// Success.
pub const EXIT_OK: u8 = 0;
/// Internal error (a bug: please report it).
pub const EXIT_INTERNAL: u8 = 1;
/// Usage error: bad flags, values out of range, bad scenario or plan.
pub const EXIT_USAGE: u8 = 2;
/// The port, the link or the unit failed (no reply, garbage, NAK, fault, restart).
pub const EXIT_DEVICE: u8 = 3;
/// The measurement ran but failed its quality checks (motion, no valid solution).
pub const EXIT_QUALITY: u8 = 4;
/// A capture does not match (replay) or cannot be read.
pub const EXIT_CAPTURE: u8 = 5;
/// A result was computed and printed on stdout, but a file it was to go to (or
/// stdout itself, or the log) could not be written.
pub const EXIT_OUTPUT: u8 = 6;
/// Interrupted by Ctrl-C, SIGTERM or SIGHUP (128 + SIGINT).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A usage error (exit 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);
/// A device or link failure (exit 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DeviceFailure(pub String);
/// A quality failure (exit 4).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct QualityFailure(pub String);
/// A capture failure (exit 5).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CaptureFailure(pub String);

/// An output failure after the result existed (exit 6).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct OutputFailure(pub String);
/// Interrupted by a signal (exit 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// Wrap a message as a usage error.
pub fn usage(s: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(s.into()))
}

/// Wrap a device error.
pub fn device_err(e: crate::device::DeviceError) -> anyhow::Error {
    use crate::device::DeviceError;
    use crate::link::LinkError;
    match e {
        DeviceError::Link(LinkError::Replay(m)) => anyhow::Error::new(CaptureFailure(m)),
        e => anyhow::Error::new(DeviceFailure(e.to_string())),
    }
}

/// The exit code of an error.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<UsageError>().is_some() {
        EXIT_USAGE
    } else if e.downcast_ref::<DeviceFailure>().is_some() {
        EXIT_DEVICE
    } else if e.downcast_ref::<QualityFailure>().is_some() {
        EXIT_QUALITY
    } else if e.downcast_ref::<CaptureFailure>().is_some() {
        EXIT_CAPTURE
    } else if e.downcast_ref::<OutputFailure>().is_some() {
        EXIT_OUTPUT
    } else if e.downcast_ref::<Interrupted>().is_some() {
        EXIT_INTERRUPTED
    } else if e.downcast_ref::<crate::solve::SolveError>().is_some() {
        EXIT_USAGE
    } else if e.downcast_ref::<std::io::Error>().is_some() {
        EXIT_DEVICE
    } else {
        EXIT_INTERNAL
    }
}

/// Logs on stderr (compact, human) and optionally as JSON lines to a file.
pub fn init_logging(verbose: u8, json_file: Option<&Path>) -> anyhow::Result<()> {
    use tracing_subscriber::fmt::format::FmtSpan;
    use tracing_subscriber::prelude::*;
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("GYROCOMPASS_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let stderr =
        tracing_subscriber::fmt::layer().with_writer(std::io::stderr).compact().with_target(false);
    let json = match json_file {
        Some(p) => {
            let f = OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .map_err(|e| usage(format!("--log-json {}: {e}", p.display())))?;
            Some(
                tracing_subscriber::fmt::layer()
                    .json()
                    .with_span_events(FmtSpan::CLOSE)
                    .with_writer(std::sync::Mutex::new(LogFile(f)))
                    .with_filter(tracing_subscriber::EnvFilter::new("debug")),
            )
        }
        None => None,
    };
    tracing_subscriber::registry().with(stderr.with_filter(filter)).with(json).init();
    Ok(())
}

/// Whether a write to the `--log-json` file has failed.
pub static LOG_WRITE_FAILED: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// The `--log-json` file: a failed write is remembered, so the command can say so
/// at its end instead of losing the log in silence.
struct LogFile(std::fs::File);

impl Write for LogFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf).inspect_err(|_| {
            LOG_WRITE_FAILED.store(true, std::sync::atomic::Ordering::Relaxed);
        })
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush().inspect_err(|_| {
            LOG_WRITE_FAILED.store(true, std::sync::atomic::Ordering::Relaxed);
        })
    }
}

/// Whether stdout failed with something other than a closed pipe.
pub static STDOUT_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Print a line on stdout; quiet on a broken pipe (`gyrocompass … | head`); any
/// other failure (a full disk) is remembered in [`STDOUT_FAILED`] for the exit code.
pub fn print_stdout(s: &str) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{s}").and_then(|_| out.flush()) {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            STDOUT_FAILED.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// Open a file a command will append records to, before any work, so a bad path
/// is a usage error and not a lost result: created if missing, never a directory.
pub fn open_for_append(path: &Path, what: &str) -> anyhow::Result<std::fs::File> {
    if path.is_dir() {
        return Err(usage(format!("{what} {}: a directory, not a file", path.display())));
    }
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| usage(format!("{what} {}: {e}", path.display())))
}

/// Append one record as a single `write` (the line and its newline together, so
/// concurrent appenders never interleave), under an exclusive lock, then sync.
pub fn append_record(f: &mut std::fs::File, line: &str) -> std::io::Result<()> {
    f.lock()?;
    let r = write_record(f, line);
    let _ = f.unlock();
    r
}

/// Write one record and its newline in a single `write`, then sync (the caller
/// holds the file's lock).
pub fn write_record(f: &mut std::fs::File, line: &str) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(line.len() + 1);
    buf.extend_from_slice(line.as_bytes());
    buf.push(b'\n');
    f.write_all(&buf).and_then(|_| f.sync_data())
}

/// Parse `230`, `230s`, `4m`, `4min`, `1.5h`, `500ms` into seconds.
pub fn parse_duration_s(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (num, mul) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("min") {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('h') {
        (n, 3600.0)
    } else {
        (t, 1.0)
    };
    let x: f64 =
        num.trim().parse().map_err(|_| format!("`{s}` is not a duration (e.g. 230s, 4m)"))?;
    let v = x * mul;
    if !v.is_finite() || v <= 0.0 || v > 86_400.0 {
        return Err(format!("duration `{s}` must be between 0 and 24 h"));
    }
    Ok(v)
}

/// Apply `KEY=VALUE` profile overrides.
pub fn apply_sets(p: &mut Profile, sets: &[String]) -> anyhow::Result<()> {
    for kv in sets {
        let (k, v) =
            kv.split_once('=').ok_or_else(|| usage(format!("--set {kv}: not KEY=VALUE")))?;
        let x: f64 =
            v.trim().parse().map_err(|_| usage(format!("--set {kv}: `{v}` is not a number")))?;
        p.set(k.trim(), x).map_err(usage)?;
    }
    Ok(())
}

/// Append one line to a file and sync it to disk before returning.
pub fn append_synced(path: &Path, line: &str) -> std::io::Result<()> {
    let mut f = OpenOptions::new().create(true).append(true).open(path)?;
    append_record(&mut f, line)
}

/// The budget as a table for people.
pub fn budget_table(b: &Budget, lat: f64, prof: &Profile, scheme: &str, dwell_s: f64) -> String {
    let mut s = format!(
        "a priori azimuth error budget ({}), profile {}, latitude {lat}°, scheme {scheme}, dwell {dwell_s} s\n",
        b.model, prof.name
    );
    s.push_str(&format!("{:<20} {:>12} {:>10}\n", "term", "1σ arcmin", "1σ arcsec"));
    for t in &b.terms {
        s.push_str(&format!(
            "{:<20} {:>12.3} {:>10.1}\n",
            t.name,
            t.sigma_deg * 60.0,
            t.sigma_deg * 3600.0
        ));
    }
    s.push_str(&format!(
        "{:<20} {:>12.3} {:>10.1}\n",
        "total (RSS, 1σ)",
        b.sigma_deg * 60.0,
        b.sigma_deg * 3600.0
    ));
    s.push_str(&format!(
        "{:<20} {:>12.3} {:>10.1}",
        "p = 0.9 (1.645σ)",
        b.p90_deg * 60.0,
        b.p90_deg * 3600.0
    ));
    s
}

/// A status for people.
pub fn status_text(st: &crate::device::Status) -> String {
    format!(
        "state {}  position {}  encoder {:.4}°  gyro {:.2} °C  supply {:.2} V  faults [{}]  boot {:#06x}  uptime {:.1} s",
        st.state,
        st.position.map(|p| p.to_string()).unwrap_or_else(|| "-".into()),
        st.encoder_deg,
        st.gyro_temp_c,
        st.supply_v,
        st.faults.join(", "),
        st.boot_id,
        st.uptime_s
    )
}

/// A measurement for people.
pub fn measurement_text(m: &Measurement, units: &[AngleUnit]) -> String {
    let az: Vec<String> = units.iter().map(|u| u.format(m.azimuth.deg)).collect();
    let mut s = format!(
        "azimuth   {}\n          ±{:.2}′ (1σ), ±{:.2}′ (p = 0.9)\npitch     {:+.4}° ± {:.2}″ (1σ)\nroll      {:+.4}° ± {:.2}″ (1σ)\nlatitude  {}°  scheme {}  profile {}  device {} {}{}\n",
        az.join("   "),
        m.azimuth.sigma_deg * 60.0,
        m.azimuth.p90_deg.unwrap_or(f64::NAN) * 60.0,
        m.pitch.deg,
        m.pitch.sigma_deg * 3600.0,
        m.roll.deg,
        m.roll.sigma_deg * 3600.0,
        m.latitude_deg,
        m.scheme,
        m.profile,
        m.device.model,
        m.device.serial,
        if m.device.simulated { " (SIMULATED)" } else { "" },
    );
    for w in &m.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    s.trim_end().to_string()
}

/// A progress bar on stderr when it is a terminal; silent otherwise.
pub struct ProgressBar {
    bar: Option<indicatif::ProgressBar>,
    label: String,
    estimate: String,
}

impl ProgressBar {
    /// A bar if `enabled`.
    pub fn new(enabled: bool) -> ProgressBar {
        let bar = enabled.then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{prefix:>12} [{bar:30}] {msg}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            b
        });
        ProgressBar { bar, label: String::new(), estimate: String::new() }
    }

    /// Clear the bar.
    pub fn finish(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for ProgressBar {
    fn phase(&mut self, phase: Phase, label: &str, position: u8, total_s: f64) {
        self.label = label.to_string();
        if let Some(b) = &self.bar {
            b.set_prefix(label.to_string());
            b.set_length((total_s * 10.0).max(1.0) as u64);
            b.set_position(0);
            let what = match phase {
                Phase::Turn => format!("turning to position {position}"),
                Phase::Return => "returning to position 0".into(),
                Phase::Identify => "identifying the unit".into(),
                Phase::Solve => "solving".into(),
                _ => format!("position {position}"),
            };
            b.set_message(format!("{what} {}", self.estimate));
        }
    }
    fn dwell(&mut self, done_s: f64, left_total_s: f64) {
        if let Some(b) = &self.bar {
            b.set_position((done_s * 10.0) as u64);
            b.set_message(format!(
                "{:.0} s of device time left {}",
                left_total_s.max(0.0),
                self.estimate
            ));
        }
    }
    fn estimate(&mut self, azimuth_deg: f64, sigma_deg: f64) {
        self.estimate = if sigma_deg.is_finite() {
            format!("· azimuth {azimuth_deg:.3}° ± {:.1}′", sigma_deg * 60.0)
        } else {
            format!("· rough azimuth {azimuth_deg:.1}°")
        };
    }
}

/// Wrap a transport in a recorder when `--record` is given. The provenance holds
/// the program, the command line (as JSON, for `gyrocompass replay`), the date and
/// the latitude.
pub fn wrap_recorder(
    t: Box<dyn crate::transport::Transport>,
    record: Option<&Path>,
    force: bool,
    command: &str,
    lat_deg: Option<f64>,
) -> anyhow::Result<Box<dyn crate::transport::Transport>> {
    let Some(path) = record else { return Ok(t) };
    if path.is_dir() {
        return Err(usage(format!("--record {}: a directory, not a file", path.display())));
    }
    if path.exists() && !force {
        return Err(usage(format!(
            "--record {}: the file exists; give another name, or --force to overwrite it",
            path.display()
        )));
    }
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let date = time::OffsetDateTime::now_utc()
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_default();
    let mut prov = vec![
        ("program", format!("gyrocompass {}", env!("CARGO_PKG_VERSION"))),
        ("command", command.to_string()),
        ("argv", serde_json::to_string(&argv).unwrap_or_default()),
        ("date", date),
    ];
    if let Some(l) = lat_deg {
        prov.push(("latitude_deg", l.to_string()));
    }
    let r = crate::transport::record::Recorder::create(t, path, &prov)
        .map_err(|e| usage(format!("--record {}: {e}", path.display())))?;
    Ok(Box::new(r))
}

/// Decode every frame of a capture: one line (or JSON object) per frame or error.
pub fn decode_capture(cap: &crate::capture::Capture, json: bool) -> Vec<String> {
    use crate::capture::Dir;
    use gyrocompass_protocol::{Decoder, Message, MsgType};
    let mut dec = [Decoder::new(), Decoder::new()];
    let mut out = vec![];
    for r in &cap.records {
        let (k, d) = match r.dir {
            Dir::ToUnit => (0, ">"),
            Dir::ToHost => (1, "<"),
        };
        for &b in &r.bytes {
            let Some(res) = dec[k].push(b) else { continue };
            let (kind, text, seq) = match res {
                Err(e) => ("rejected", e.to_string(), None),
                Ok(f) => {
                    let name =
                        MsgType::from_code(f.header.msg_type).map(|t| t.name()).unwrap_or("?");
                    match Message::from_frame(&f) {
                        Ok(m) => ("frame", format!("{name} {m:?}"), Some(f.header.seq)),
                        Err(e) => ("bad_message", format!("{name}: {e}"), Some(f.header.seq)),
                    }
                }
            };
            if json {
                out.push(
                    serde_json::json!({
                        "line": r.line, "t_s": r.t_s, "dir": d, "kind": kind, "seq": seq,
                        "crc": if kind == "rejected" { "bad" } else { "ok" }, "text": text,
                    })
                    .to_string(),
                );
            } else {
                let seq = seq.map(|s| format!("#{s:<3}")).unwrap_or_else(|| "    ".into());
                out.push(format!("{:>12.6} {d} {seq} line {:<6} {kind:<11} {text}", r.t_s, r.line));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations() {
        assert_eq!(parse_duration_s("230s").unwrap(), 230.0);
        assert_eq!(parse_duration_s("4m").unwrap(), 240.0);
        assert_eq!(parse_duration_s("500ms").unwrap(), 0.5);
        assert_eq!(parse_duration_s("10").unwrap(), 10.0);
        for bad in ["", "-3s", "abc", "nan", "1e9h", "0"] {
            assert!(parse_duration_s(bad).is_err(), "{bad}");
        }
    }
}
