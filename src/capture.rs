//! The capture format (`docs/capture.md`): a text file of `# key: value` provenance
//! lines, then one line per chunk on the wire, both directions, with a timestamp.
//! Diffable, greppable, appendable, replayable.

use std::path::Path;

/// First line of every capture.
pub const MAGIC: &str = "# gyrocompass capture v1";

/// Direction of a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dir {
    /// Host → unit (`>`).
    ToUnit,
    /// Unit → host (`<`).
    ToHost,
}

/// One chunk on the wire.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Line number in the file (1-based).
    pub line: usize,
    /// Transport clock, s (device time on a virtual clock, wall time on a real line).
    pub t_s: f64,
    /// Direction.
    pub dir: Dir,
    /// Where its bytes lie in the capture's [`Capture::data`]: `Capture::bytes`.
    pub span: std::ops::Range<usize>,
}

/// A parsed capture.
#[derive(Debug, Clone, Default)]
pub struct Capture {
    /// Provenance, in file order.
    pub header: Vec<(String, String)>,
    /// The chunks.
    pub records: Vec<Record>,
    /// Every chunk's bytes, one after the other (one buffer for the whole file
    /// instead of one allocation per line).
    pub data: Vec<u8>,
    /// Phase marks: (line, text).
    pub marks: Vec<(usize, String)>,
    /// Whether the capture says how it ended (`# end: …`).
    pub end: Option<String>,
    /// Lines in the file.
    pub lines: usize,
    /// Where the file was torn (the last line, cut short without its newline, as
    /// power loss or a kill leaves it): (line, what is wrong). Everything before it
    /// is read.
    pub torn: Option<(usize, String)>,
}

/// Largest capture read, bytes (a day-long 100 Hz run is about 200 MB).
pub const MAX_CAPTURE_BYTES: u64 = 1 << 30;
/// Largest line of a capture, bytes (a chunk of 64 KiB of hex).
pub const MAX_LINE_BYTES: usize = 200_000;
/// Largest timestamp, s (about 31 years).
pub const MAX_TIMESTAMP_S: f64 = 1e9;

/// Why a capture cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CaptureError {
    /// The file could not be read.
    #[error("cannot read capture {path}: {msg}")]
    Io {
        /// Path.
        path: String,
        /// OS message.
        msg: String,
    },
    /// A line is malformed.
    #[error("capture {}line {line}: {msg}", if path.is_empty() { String::new() } else { format!("{path} ") })]
    Line {
        /// The capture's path (empty for text parsed in memory).
        path: String,
        /// Line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A stop was requested while a pipe was being read.
    #[error("capture {path}: interrupted while waiting for data")]
    Interrupted {
        /// Path.
        path: String,
    },
}

impl CaptureError {
    /// Its class: a stop while waiting for it, or a capture that cannot be read.
    pub fn class(&self) -> crate::error::Class {
        match self {
            CaptureError::Interrupted { .. } => crate::error::Class::Interrupted,
            _ => crate::error::Class::Capture,
        }
    }
}

impl CaptureError {
    fn from_file(e: crate::files::FileError) -> CaptureError {
        use crate::files::FileError;
        match e {
            FileError::Interrupted { path } => CaptureError::Interrupted { path },
            FileError::Io { path, source } => CaptureError::Io { path, msg: source.to_string() },
            FileError::Kind { path, kind, hint } => {
                CaptureError::Io { path, msg: format!("{kind}, not a regular file{hint}") }
            }
            FileError::Idle { path, secs } => {
                CaptureError::Io { path, msg: format!("no data for {secs} s from the pipe") }
            }
            e => CaptureError::Io { path: String::new(), msg: e.to_string() },
        }
    }

    /// The same error, naming the capture's file where it named none.
    fn in_file(self, file: &Path) -> CaptureError {
        match self {
            CaptureError::Line { path, line, msg } if path.is_empty() => {
                CaptureError::Line { path: file.display().to_string(), line, msg }
            }
            e => e,
        }
    }

    fn empty_file() -> CaptureError {
        CaptureError::Line {
            path: String::new(),
            line: 1,
            msg: format!("the file is empty: not a gyrocompass capture (expected `{MAGIC}`)"),
        }
    }

    fn not_magic() -> CaptureError {
        CaptureError::Line {
            path: String::new(),
            line: 1,
            msg: format!("not a gyrocompass capture (expected `{MAGIC}`)"),
        }
    }
}

impl Capture {
    /// A record's bytes.
    pub fn bytes(&self, r: &Record) -> &[u8] {
        &self.data[r.span.clone()]
    }

    /// A header value by key (the first).
    pub fn get(&self, key: &str) -> Option<&str> {
        self.header.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// Parse capture text. Lines may end in LF or CRLF. A malformed last line
    /// without its newline is a tear (`torn`), not an error.
    pub fn parse(text: &str) -> Result<Capture, CaptureError> {
        let mut c = Capture::default();
        if text.is_empty() {
            return Err(CaptureError::empty_file());
        }
        // (Lines found by memchr: the text's `split('\n')` goes a word at a time.)
        let mut lines: Vec<&str> = Vec::with_capacity(text.len() / 64 + 1);
        c.data.reserve(text.len() / 3);
        let mut start = 0;
        for nl in memchr::memchr_iter(b'\n', text.as_bytes()) {
            lines.push(&text[start..nl]);
            start = nl + 1;
        }
        lines.push(&text[start..]);
        let last = lines.len();
        let torn_ok = !text.ends_with('\n');
        for (i, raw) in lines.into_iter().enumerate() {
            let line = i + 1;
            c.lines = line;
            match c.parse_line(line, raw.strip_suffix('\r').unwrap_or(raw)) {
                Ok(()) => {}
                Err(CaptureError::Line { line, msg, .. })
                    if torn_ok && line == last && line > 1 =>
                {
                    c.torn = Some((line, msg));
                }
                Err(e) => return Err(e),
            }
        }
        Ok(c)
    }

    fn parse_line(&mut self, line: usize, raw: &str) -> Result<(), CaptureError> {
        let c = self;
        let err = |line, msg: String| CaptureError::Line { path: String::new(), line, msg };
        {
            if raw.len() > MAX_LINE_BYTES {
                return Err(err(
                    line,
                    format!("a line of {} bytes (at most {MAX_LINE_BYTES})", raw.len()),
                ));
            }
            if raw.is_empty() {
                return Ok(());
            }
            if line == 1 {
                if raw != MAGIC {
                    return Err(CaptureError::not_magic());
                }
                return Ok(());
            }
            if let Some(rest) = raw.strip_prefix("# ") {
                let (k, v) = rest.split_once(": ").unwrap_or((rest, ""));
                match k {
                    "phase" => c.marks.push((line, v.to_string())),
                    "end" => c.end = Some(v.to_string()),
                    "link-error" => c.marks.push((line, rest.to_string())),
                    _ if c.records.is_empty() => c.header.push((k.to_string(), v.to_string())),
                    _ => c.marks.push((line, rest.to_string())),
                }
                return Ok(());
            }
            let (t, d, hex) = split3(raw);
            let t_s: f64 = parse_seconds(t)
                .filter(|x: &f64| (0.0..=MAX_TIMESTAMP_S).contains(x))
                .ok_or_else(|| {
                err(line, format!("bad timestamp `{t}` (seconds, 0 to {MAX_TIMESTAMP_S:e})"))
            })?;
            let dir = match d {
                ">" => Dir::ToUnit,
                "<" => Dir::ToHost,
                _ => return Err(err(line, format!("bad direction `{d}` (expected > or <)"))),
            };
            // The common case in one pass over the bytes; anything irregular goes
            // through the token loop below, which names what is wrong.
            let at = c.data.len();
            if hex_bytes(hex.as_bytes(), &mut c.data).is_some() && c.data.len() > at {
                c.records.push(Record { line, t_s, dir, span: at..c.data.len() });
                return Ok(());
            }
            c.data.truncate(at);
            let mut bytes = Vec::with_capacity(hex.len() / 3 + 1);
            for tok in hex.split(' ').filter(|x| !x.is_empty()) {
                if tok.len() != 2 {
                    return Err(err(line, format!("bad byte `{tok}` (two hex digits each)")));
                }
                bytes.push(
                    u8::from_str_radix(tok, 16)
                        .map_err(|_| err(line, format!("bad byte `{tok}`")))?,
                );
            }
            if bytes.is_empty() {
                return Err(err(line, "a chunk with no bytes (the line is cut short)".into()));
            }
            c.data.extend_from_slice(&bytes);
            c.records.push(Record { line, t_s, dir, span: at..c.data.len() });
        }
        Ok(())
    }

    /// A capture file's header alone (its `# key: value` lines before the first
    /// record; no records), read no further: what `replay` needs to know which command to
    /// run. The records are parsed once, by the replay transport.
    pub fn read_header(path: &Path) -> Result<Capture, CaptureError> {
        use std::io::{BufRead, Read};
        let io = |msg: String| CaptureError::Io { path: path.display().to_string(), msg };
        if let Some(c) = piped(path) {
            return Ok(c);
        }
        let f = crate::files::open(path, crate::files::Accept::RegularOrPipe)
            .map_err(CaptureError::from_file)?;
        if f.is_pipe() {
            // A pipe is read once: whole, and kept for the replay that follows.
            return Capture::read_input(path, f);
        }
        let mut c = Capture::default();
        // Every line bounded: a header line is short, and a file without newlines
        // is not read whole.
        let mut r = std::io::BufReader::new(f).take(64 * MAX_LINE_BYTES as u64);
        let mut buf = Vec::new();
        let mut saw_magic = false;
        for line in 1.. {
            buf.clear();
            // The first line is the magic or the file is not a capture.
            let limit = if line == 1 { MAGIC.len() + 2 } else { MAX_LINE_BYTES + 2 };
            let n = (&mut r)
                .take(limit as u64)
                .read_until(b'\n', &mut buf)
                .map_err(|e| io(e.to_string()))?;
            if n == 0 {
                break;
            }
            let text = String::from_utf8_lossy(&buf);
            let raw = text.trim_end_matches('\n').trim_end_matches('\r');
            if line == 1 {
                if raw != MAGIC {
                    return Err(CaptureError::not_magic().in_file(path));
                }
                saw_magic = true;
                continue;
            }
            if !raw.is_empty() && !raw.starts_with("# ") {
                break;
            }
            c.parse_line(line, raw).map_err(|e| e.in_file(path))?;
        }
        if !saw_magic {
            return Err(CaptureError::empty_file().in_file(path));
        }
        Ok(c)
    }

    /// Read and parse a capture file, at most [`MAX_CAPTURE_BYTES`] of it.
    /// A regular file or a pipe (`<(zcat run.capture.gz)`); a pipe is read once
    /// and what it gave is kept for the rest of the process, so a command that
    /// reads its capture twice (`replay`, `report`) reads the pipe once.
    pub fn read(path: &Path) -> Result<Capture, CaptureError> {
        if let Some(c) = piped(path) {
            return Ok(c);
        }
        let f = crate::files::open(path, crate::files::Accept::RegularOrPipe)
            .map_err(CaptureError::from_file)?;
        Capture::read_input(path, f)
    }

    /// Read and parse a capture from an input already open (see [`Capture::read`]).
    pub fn read_input(path: &Path, f: crate::files::Input) -> Result<Capture, CaptureError> {
        use std::io::Read;
        let io =
            |e: std::io::Error| CaptureError::from_file(crate::files::FileError::from_io(path, e));
        let pipe = f.is_pipe();
        let mut f = f;
        let mut bytes = vec![0u8; MAGIC.len()];
        let mut got = 0;
        while got < bytes.len() {
            match f.read(&mut bytes[got..]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) => return Err(io(e)),
            }
        }
        bytes.truncate(got);
        if got == 0 {
            return Capture::parse("").map_err(|e| e.in_file(path));
        }
        if bytes != MAGIC.as_bytes() {
            return Err(CaptureError::Line {
                path: path.display().to_string(),
                line: 1,
                msg: format!("not a gyrocompass capture (expected `{MAGIC}`)"),
            });
        }
        // Sized once from the file's length (bounded), not grown by doubling.
        let len = f.size_hint().min(MAX_CAPTURE_BYTES + 1);
        bytes.reserve(len as usize);
        (&mut f).take(MAX_CAPTURE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
        if bytes.len() as u64 > MAX_CAPTURE_BYTES {
            return Err(CaptureError::Io {
                path: path.display().to_string(),
                msg: format!("larger than {MAX_CAPTURE_BYTES} bytes: not a capture"),
            });
        }
        let text = match std::str::from_utf8(&bytes) {
            Ok(t) => t,
            Err(e) => {
                let at = e.valid_up_to();
                let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
                return Err(CaptureError::Line {
                    path: path.display().to_string(),
                    line,
                    msg: format!("not UTF-8 text at byte {at}: not a gyrocompass capture"),
                });
            }
        };
        let c = Capture::parse(text).map_err(|e| e.in_file(path))?;
        if pipe {
            PIPED.lock().unwrap_or_else(|e| e.into_inner()).push((path.to_path_buf(), c.clone()));
        }
        Ok(c)
    }
}

/// The captures read from pipes in this process, by path.
static PIPED: std::sync::Mutex<Vec<(std::path::PathBuf, Capture)>> = std::sync::Mutex::new(vec![]);

/// A capture this process already read from the pipe at `path`.
fn piped(path: &Path) -> Option<Capture> {
    let v = PIPED.lock().unwrap_or_else(|e| e.into_inner());
    v.iter().find(|(p, _)| p == path).map(|(_, c)| c.clone())
}

/// The revision of the measurement method a capture was made with (`# method:`),
/// so a replay runs the method as recorded: 2 closes the classic scheme with a
/// check dwell (`--heading-check`); 3 takes the symmetric scheme where none is named
/// standing clear of a vehicle (`Scheme::default_for`), and gives it its own fast
/// timing (`Timing::fitted_to`: shorter preliminaries, dwells to 0.1 s). A capture
/// without the line is of revision 1, which had no check dwell.
pub const METHOD_REVISION: u32 = 3;

/// The provenance lines of a new capture: the program and its version, the
/// command and its arguments as JSON (what `replay` re-runs), the host's UTC date,
/// and the site latitude where the command has one.
pub fn provenance(
    command: &str,
    argv: &[String],
    lat_deg: Option<f64>,
) -> Vec<(&'static str, String)> {
    let date = crate::units::utc_now();
    let cwd = std::env::current_dir().ok();
    let argv: Vec<String> = argv.iter().map(|a| relative_arg(a, cwd.as_deref())).collect();
    let mut prov = vec![
        ("program", format!("gyrocompass {}", env!("CARGO_PKG_VERSION"))),
        ("method", METHOD_REVISION.to_string()),
        ("command", command.to_string()),
        ("argv", serde_json::to_string(&argv).unwrap_or_default()),
        ("date", date),
    ];
    if let Some(l) = lat_deg {
        prov.push(("latitude_deg", l.to_string()));
    }
    prov
}

/// An argument as a capture records it: an absolute path under the working
/// directory (alone or as `--flag=PATH`) is written relative to it, so that a
/// capture's provenance does not depend on the machine or the directory it was
/// made in. Paths elsewhere stay as given: a replay may need them (a profile file),
/// and they say where an input came from.
fn relative_arg(arg: &str, cwd: Option<&std::path::Path>) -> String {
    let Some(cwd) = cwd else { return arg.to_string() };
    let (flag, path) = match arg.split_once('=') {
        Some((f, p)) if f.starts_with("--") => (Some(f), p),
        _ => (None, arg),
    };
    let rel = std::path::Path::new(path).strip_prefix(cwd).ok().filter(|_| path.starts_with('/'));
    match (flag, rel) {
        (_, None) => arg.to_string(),
        (None, Some(r)) if r.as_os_str().is_empty() => ".".into(),
        (Some(f), Some(r)) if r.as_os_str().is_empty() => format!("{f}=."),
        (None, Some(r)) => r.display().to_string(),
        (Some(f), Some(r)) => format!("{f}={}", r.display()),
    }
}

/// Bytes as the capture writes them: two lowercase hex digits, space-separated.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// Decode every frame of a capture: one line (or JSON object) per frame or error.
pub fn decode(cap: &Capture, json: bool) -> Vec<String> {
    use crate::capture::Dir;
    use gyrocompass_protocol::{Decoder, Message, MsgType};
    let mut dec = [Decoder::new(), Decoder::new()];
    let mut out = vec![];
    // The markers (`# phase: …`, `# identify: …`) where they stand among the frames.
    let mut marks = cap.marks.iter().peekable();
    let mark = |out: &mut Vec<String>, line: usize, text: &str| {
        if json {
            out.push(serde_json::json!({"line": line, "kind": "marker", "text": text}).to_string());
        } else {
            out.push(format!("# {text}"));
        }
    };
    for r in &cap.records {
        while let Some((l, t)) = marks.next_if(|(l, _)| *l < r.line) {
            mark(&mut out, *l, t);
        }
        let (k, d) = match r.dir {
            Dir::ToUnit => (0, ">"),
            Dir::ToHost => (1, "<"),
        };
        for &b in cap.bytes(r) {
            let Some(res) = dec[k].push(b) else { continue };
            // The message's fields as JSON too (docs/protocol.md's names), so a
            // script reads them with `jq` and not from the text.
            let mut fields = None;
            let (kind, text, seq) = match res {
                Err(e) => ("rejected", e.to_string(), None),
                Ok(f) => {
                    let name =
                        MsgType::from_code(f.header.msg_type).map(|t| t.name()).unwrap_or("?");
                    match Message::from_frame(&f) {
                        Ok(m) => {
                            if json {
                                fields = serde_json::to_value(&m)
                                    .ok()
                                    .and_then(|v| v.get("fields").cloned())
                                    .or(Some(serde_json::json!({})));
                            }
                            (
                                "frame",
                                format!("{name} {}", readable(&format!("{m:?}"))),
                                Some(f.header.seq),
                            )
                        }
                        Err(e) => ("bad_message", format!("{name}: {e}"), Some(f.header.seq)),
                    }
                }
            };
            if json {
                out.push(
                    serde_json::json!({
                        "line": r.line, "t_s": r.t_s, "dir": d, "kind": kind, "seq": seq,
                        "crc": if kind == "rejected" { "bad" } else { "ok" },
                        "type": if kind == "rejected" { None } else { text.split(' ').next() },
                        "fields": fields,
                        "text": text,
                    })
                    .to_string(),
                );
            } else {
                let seq = seq.map(|s| format!("#{s:<3}")).unwrap_or_else(|| "    ".into());
                out.push(format!("{:>12.6} {d} {seq} line {:<6} {kind:<11} {text}", r.t_s, r.line));
            }
        }
    }
    for (l, t) in marks {
        mark(&mut out, *l, t);
    }
    out
}

/// A timestamp as `str::parse::<f64>` reads it. The recorder's form, `123.456789`
/// (at most 15 digits), takes Clinger's fast path: the digits as an integer (exact
/// below 2⁵³) over a power of ten (exact up to 10²²) is one correctly rounded
/// division, the very f64 the full parser gives. Anything else goes to the parser.
fn parse_seconds(t: &str) -> Option<f64> {
    const POW10: [f64; 16] =
        [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15];
    let b = t.as_bytes();
    let (mut m, mut digits, mut frac, mut dot) = (0u64, 0usize, 0usize, false);
    for &c in b {
        match c {
            b'0'..=b'9' => {
                m = m * 10 + u64::from(c - b'0');
                digits += 1;
                frac += usize::from(dot);
            }
            b'.' if !dot => dot = true,
            _ => return t.parse().ok(),
        }
        if digits > 15 {
            return t.parse().ok();
        }
    }
    if digits == 0 {
        return t.parse().ok();
    }
    Some(m as f64 / POW10[frac])
}

/// `raw.splitn(3, ' ')` as three parts ("" for those missing), found a byte at a
/// time: a record's first two fields are a few characters long.
fn split3(raw: &str) -> (&str, &str, &str) {
    fn cut(s: &str) -> (&str, &str) {
        match s.bytes().position(|b| b == b' ') {
            // A space is one byte: both sides are whole characters.
            Some(k) => (&s[..k], &s[k + 1..]),
            None => (s, ""),
        }
    }
    let (t, rest) = cut(raw);
    let (d, hex) = cut(rest);
    (t, d, hex)
}

/// The byte two hex digits make, indexed by the first digit's character × 256 plus
/// the second's; 0x100 where either is no hex digit (128 KiB, built at compile time).
static PAIR: [u16; 65536] = {
    const fn digit(c: u8) -> u16 {
        match c {
            b'0'..=b'9' => (c - b'0') as u16,
            b'a'..=b'f' => (c - b'a' + 10) as u16,
            b'A'..=b'F' => (c - b'A' + 10) as u16,
            _ => 0x100,
        }
    }
    let mut t = [0u16; 65536];
    let mut i = 0;
    while i < 65536 {
        let (a, b) = (digit((i >> 8) as u8), digit(i as u8));
        t[i] = if a > 15 || b > 15 { 0x100 } else { a << 4 | b };
        i += 1;
    }
    t
};

/// Space-separated two-digit hex bytes (`00 1b ff`), appended to `out`; None if the
/// text is not exactly that (and then `out` holds some of them).
fn hex_bytes(h: &[u8], out: &mut Vec<u8>) -> Option<()> {
    // The byte of the pair of digits at `i` and `i + 1`, if both are hex digits.
    let pair = |i: usize| {
        let v = PAIR[usize::from(*h.get(i)?) << 8 | usize::from(*h.get(i + 1)?)];
        (v <= 0xFF).then_some(v as u8)
    };
    let base = out.len();
    out.resize(base + h.len() / 3 + 1, 0);
    let (mut i, mut o) = (0, base);
    // What the recorder writes: "hh " after "hh ", eight bytes (24 characters) at a
    // time: each pair of digits read at once through PAIR, judged once per eight.
    for c in h.chunks_exact(24) {
        let c: &[u8; 24] = c.try_into().expect("24 characters");
        let (mut flags, mut gaps) = (0u16, 0u8);
        let w: &mut [u8; 8] = (&mut out[o..o + 8]).try_into().expect("8 bytes");
        for k in 0..8 {
            let v = PAIR[usize::from(c[3 * k]) << 8 | usize::from(c[3 * k + 1])];
            flags |= v;
            gaps |= c[3 * k + 2] ^ b' ';
            w[k] = v as u8;
        }
        if flags > 0xFF || gaps != 0 {
            break;
        }
        i += 24;
        o += 8;
    }
    out.truncate(o);
    // The rest, and any other spacing.
    while i < h.len() {
        if h[i] == b' ' {
            i += 1;
            continue;
        }
        out.push(pair(i)?);
        if h.get(i + 2).is_some_and(|c| *c != b' ') {
            return None;
        }
        i += 2;
    }
    Some(())
}

/// A message's debug text for people: byte arrays that hold printable text
/// (`model: [57, 65, 49, …]`) become the text (`model: "9A1…"`), trailing NULs dropped.
fn readable(debug: &str) -> String {
    let mut out = String::with_capacity(debug.len());
    let mut rest = debug;
    while let Some(i) = rest.find('[') {
        out.push_str(&rest[..i]);
        let Some(j) = rest[i..].find(']') else {
            out.push_str(&rest[i..]);
            rest = "";
            break;
        };
        let inner = &rest[i + 1..i + j];
        let bytes: Option<Vec<u8>> =
            inner.split(',').map(|x| x.trim().parse::<u8>().ok()).collect();
        match bytes {
            Some(b)
                if b.len() >= 4
                    && b.iter().all(|&c| c == 0 || (0x20..0x7f).contains(&c))
                    && b.iter().any(|&c| c != 0) =>
            {
                let t: String = b.iter().take_while(|&&c| c != 0).map(|&c| c as char).collect();
                out.push_str(&format!("{t:?}"));
            }
            _ => out.push_str(&rest[i..=i + j]),
        }
        rest = &rest[i + j + 1..];
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capture_records_paths_under_the_working_directory_relative_to_it() {
        let cwd = std::path::Path::new("/work/site");
        let r = |a: &str| relative_arg(a, Some(cwd));
        assert_eq!(r("/work/site/runs/a.capture"), "runs/a.capture");
        assert_eq!(r("--record=/work/site/a.capture"), "--record=a.capture");
        assert_eq!(r("/work/site"), ".");
        // Elsewhere, not a path, or only a name that starts the same: as given.
        assert_eq!(r("/work/sitex/a"), "/work/sitex/a");
        assert_eq!(r("/etc/unit.toml"), "/etc/unit.toml");
        assert_eq!(r("sim:azimuth=30"), "sim:azimuth=30");
        assert_eq!(r("--lat=55.7"), "--lat=55.7");
        assert_eq!(relative_arg("/work/site/a", None), "/work/site/a");
    }

    #[test]
    fn seconds_are_read_as_the_parser_reads_them() {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut cases: Vec<String> = [
            "0",
            "0.0",
            "1.",
            ".5",
            "000.000100",
            "123.456789",
            "1e3",
            "-1",
            "",
            ".",
            "1.2.3",
            "12345678901234567",
            "9999999.99999999",
            "0.000000000000001",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let int = x % 10u64.pow((x >> 40) as u32 % 10);
            let places = (x >> 50) as usize % 10;
            let frac = (x >> 20) % 10u64.pow(places as u32);
            cases.push(if places == 0 {
                format!("{int}")
            } else {
                format!("{int}.{frac:0places$}")
            });
        }
        for c in &cases {
            let want: Option<f64> = c.parse().ok();
            assert_eq!(parse_seconds(c).map(f64::to_bits), want.map(f64::to_bits), "{c:?}");
        }
    }

    #[test]
    fn split3_is_splitn_3() {
        for raw in [
            "",
            "a",
            "a ",
            "a b",
            "a b c d",
            "a  b",
            " a",
            "12.5 < 00 01",
            "x\u{e9} \u{e9} \u{e9}\u{e9} z",
        ] {
            let mut p = raw.splitn(3, ' ');
            let want = (p.next().unwrap_or(""), p.next().unwrap_or(""), p.next().unwrap_or(""));
            assert_eq!(split3(raw), want, "{raw:?}");
        }
    }

    #[test]
    fn hex_bytes_in_one_pass_agree_with_the_token_parser() {
        let hex_of = |h: &[u8]| {
            let mut v = vec![0xAA];
            hex_bytes(h, &mut v).map(|_| v[1..].to_vec())
        };
        assert_eq!(hex_of(b"00 1b ff"), Some(vec![0, 0x1b, 0xff]));
        assert_eq!(hex_of(b"00  1B "), Some(vec![0, 0x1b]));
        assert_eq!(hex_of(b"0a 1B  c3 d4"), Some(vec![0x0a, 0x1b, 0xc3, 0xd4]));
        for bad in [&b"0"[..], b"001", b"0g", b"00 1", b"+1", b"00 01 0g 02", b"00 01\t02"] {
            assert_eq!(hex_of(bad), None, "{:?}", std::str::from_utf8(bad));
        }
        // Lines as the recorder writes them, across the eight-at-a-time path's
        // edges, and each one with any one character made wrong.
        for n in 0..40usize {
            let bytes: Vec<u8> = (0..n).map(|k| (k * 37 + 11) as u8).collect();
            let line: String =
                bytes.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ");
            assert_eq!(hex_of(line.as_bytes()), Some(bytes.clone()), "{line}");
            let upper = line.to_uppercase();
            assert_eq!(hex_of(upper.as_bytes()), Some(bytes.clone()), "{upper}");
            for at in 0..line.len() {
                for wrong in [b'g', b'\t', b'-'] {
                    let mut l = line.clone().into_bytes();
                    l[at] = wrong;
                    assert_eq!(hex_of(&l), None, "{:?}", String::from_utf8_lossy(&l));
                }
            }
        }
    }

    #[test]
    fn byte_arrays_of_text_read_as_text() {
        assert_eq!(
            readable("X { model: [57, 65, 49, 56, 52, 0, 0], n: 3 }"),
            "X { model: \"9A184\", n: 3 }"
        );
        assert_eq!(readable("S([1, 2, 3, 200])"), "S([1, 2, 3, 200])");
        assert_eq!(readable("a [b"), "a [b");
    }

    #[test]
    fn parse_and_errors() {
        let text = format!("{MAGIC}\n# program: x\n0.001000 > 00 01 00\n0.002000 < 00 02 00\n# phase: plus\n# end: ok\n");
        let c = Capture::parse(&text).unwrap();
        assert_eq!(c.get("program"), Some("x"));
        assert_eq!(c.records.len(), 2);
        assert_eq!(c.records[1].dir, Dir::ToHost);
        assert_eq!(c.marks, vec![(5, "plus".to_string())]);
        assert_eq!(c.end.as_deref(), Some("ok"));
        for (bad, line) in [
            (format!("{MAGIC}\n0.1 > 0g\n"), 2),
            (format!("{MAGIC}\n0.1 ? 00\n"), 2),
            (format!("{MAGIC}\nx > 00\n"), 2),
            (format!("{MAGIC}\n0.1 > 0\n"), 2),
            (format!("{MAGIC}\n0.1 >\n"), 2),
            ("hello\n".to_string(), 1),
        ] {
            match Capture::parse(&bad) {
                Err(CaptureError::Line { line: l, .. }) => assert_eq!(l, line, "{bad:?}"),
                r => panic!("{bad:?}: {r:?}"),
            }
        }
    }
}
