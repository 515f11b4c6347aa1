//! The recorder: a tee on any transport that writes every chunk on the wire to a
//! capture file (`docs/capture.md`) as it happens, flushed and synced to disk at
//! every phase boundary and at the end, so a crash or power loss leaves a valid
//! capture of all that came before.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::Duration;

use gyrocompass_protocol::{message::model_str, Decoder, Message};

use super::Transport;
use crate::capture::{hex, MAGIC};

/// A transport that records.
pub struct Recorder {
    inner: Box<dyn Transport>,
    out: BufWriter<File>,
    from_unit: Decoder,
    identified: bool,
    /// The first write error; the measurement goes on without the capture.
    failed: Option<String>,
}

impl Recorder {
    /// Record `inner` to `path`, with provenance lines: a new file, created
    /// exclusively (two recorders cannot both get one name), or with `replace`
    /// an existing one truncated.
    pub fn create(
        inner: Box<dyn Transport>,
        path: &Path,
        replace: bool,
        provenance: &[(&str, String)],
    ) -> io::Result<Recorder> {
        let f = if replace { File::create(path)? } else { crate::files::create_new(path)? };
        let mut out = BufWriter::new(f);
        writeln!(out, "{MAGIC}")?;
        for (k, v) in provenance {
            writeln!(out, "# {k}: {}", v.replace('\n', " "))?;
        }
        writeln!(out, "# port: {}", inner.describe())?;
        writeln!(out, "# baud: {}", inner.baud())?;
        if let Some(s) = inner.simulated() {
            writeln!(out, "# scenario: {s}")?;
        }
        let mut r =
            Recorder { inner, out, from_unit: Decoder::new(), identified: false, failed: None };
        r.sync()?;
        Ok(r)
    }

    fn sync(&mut self) -> io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_data()
    }

    /// A failing disk must not stop the measurement: the first error is reported at
    /// once on stderr and kept for the result; later writes are not tried.
    fn check(&mut self, r: io::Result<()>) {
        if let Err(e) = r {
            if self.failed.is_none() {
                let msg = format!(
                    "the capture could not be written ({e}); the measurement goes on without it"
                );
                tracing::warn!("{msg}");
                self.failed = Some(msg);
            }
        }
    }

    /// A failure of the line itself (the unit or its server gone), recorded so
    /// that a replay ends as the recording did: `# link-error: OP KIND MESSAGE`.
    fn link_error(&mut self, op: &str, e: &io::Error) {
        if self.failed.is_some() {
            return;
        }
        let msg = e.to_string().replace('\n', " ");
        let r =
            writeln!(self.out, "# link-error: {op} {:?} {msg}", e.kind()).and_then(|_| self.sync());
        self.check(r);
    }

    /// A record of `bytes` at `t` of the transport's clock.
    fn line(&mut self, t: Duration, dir: char, bytes: &[u8]) {
        if self.failed.is_some() {
            return;
        }
        let t = t.as_secs_f64();
        let r = writeln!(self.out, "{t:.6} {dir} {}", hex(bytes));
        self.check(r);
    }
}

impl Transport for Recorder {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        let t = self.inner.clock();
        self.line(t, '>', bytes);
        let r = self.inner.send(bytes);
        if let Err(e) = &r {
            self.link_error("send", e);
        }
        r
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let n = match self.inner.recv(buf, timeout) {
            Ok(n) => n,
            Err(e) => {
                self.link_error("recv", &e);
                return Err(e);
            }
        };
        if n > 0 {
            // Stamped when the bytes arrived, the instant the turnaround counts from
            // (not after this call returned: a busy host would shorten the gap
            // the capture shows).
            let t = self.inner.rx_clock().unwrap_or_else(|| self.inner.clock());
            self.line(t, '<', &buf[..n]);
            if !self.identified {
                for &b in &buf[..n] {
                    if let Some(Ok(f)) = self.from_unit.push(b) {
                        if let Ok(Message::IdentifyReply {
                            model,
                            serial,
                            firmware,
                            protocol_version,
                            pulse_weight_narcsec,
                            ..
                        }) = Message::from_frame(&f)
                        {
                            self.identified = true;
                            let r = writeln!(
                                self.out,
                                "# identify: model={} serial={serial} firmware={}.{}.{} protocol={protocol_version} pulse_narcsec={pulse_weight_narcsec}",
                                model_str(&model),
                                firmware[0],
                                firmware[1],
                                firmware[2]
                            );
                            self.check(r);
                        }
                    }
                }
            }
        }
        Ok(n)
    }

    fn idle(&mut self, d: Duration) {
        self.inner.idle(d)
    }

    fn turnaround(&mut self) {
        self.inner.turnaround()
    }

    fn rx_clock(&self) -> Option<Duration> {
        self.inner.rx_clock()
    }

    fn baud(&self) -> u32 {
        self.inner.baud()
    }

    fn set_unit_rate(&mut self, rate: f64) {
        self.inner.set_unit_rate(rate)
    }

    fn clock(&self) -> Duration {
        self.inner.clock()
    }

    fn describe(&self) -> String {
        format!("{} (recorded)", self.inner.describe())
    }

    fn simulated(&self) -> Option<String> {
        self.inner.simulated()
    }

    fn mark(&mut self, note: &str) {
        if self.failed.is_some() {
            return;
        }
        let r = writeln!(self.out, "# phase: {note}").and_then(|_| self.sync());
        self.check(r);
    }

    fn finish(&mut self, outcome: &str) -> io::Result<()> {
        if self.failed.is_none() {
            let r = writeln!(self.out, "# end: {}", outcome.replace('\n', " "))
                .and_then(|_| self.sync());
            self.check(r);
        }
        self.inner.finish(outcome)
    }

    fn fault(&self) -> Option<String> {
        self.failed.clone().or_else(|| self.inner.fault())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.sync();
    }
}
