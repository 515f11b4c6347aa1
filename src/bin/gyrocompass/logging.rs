//! Logging: compact human lines on stderr, optionally JSON lines to a file; a
//! failed write to the file is remembered for the exit code.

use std::io::Write;
use std::path::Path;

/// Logs on stderr (compact, human) and optionally as JSON lines to a file.
pub fn init_logging(verbose: u8, quiet: bool, json_file: Option<&Path>) -> anyhow::Result<()> {
    use tracing_subscriber::fmt::format::FmtSpan;
    use tracing_subscriber::prelude::*;
    let level = match verbose {
        _ if quiet => "error",
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    // GYROCOMPASS_LOG, then the ecosystem's RUST_LOG, then -v…: a filter in the
    // environment wins over the flag (as cargo and ripgrep do).
    let filter = tracing_subscriber::EnvFilter::try_from_env("GYROCOMPASS_LOG")
        .or_else(|_| tracing_subscriber::EnvFilter::try_from_env("RUST_LOG"))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    // Colour only on a terminal, and never with NO_COLOR set (no-color.org): a pipe
    // or a file gets plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr())
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(|| AboveBar)
        .with_ansi(ansi)
        .compact()
        .with_target(false);
    let json = match json_file {
        Some(p) => {
            let f = crate::output::open_for_append(p, "--log-json")?;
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

/// stderr, above the progress bar when one is on screen (each event is one write).
struct AboveBar;

impl Write for AboveBar {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        crate::progress::write_above(buf).map(|_| buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}
