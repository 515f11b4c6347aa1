//! Durable appends: one record and its newline in a single `write`, under an
//! exclusive lock where the caller does not hold one, synced to disk before the
//! call returns, so concurrent appenders never interleave and a crash leaves whole
//! lines (`--output`, the survey journal).
//!
//! Owns the append discipline. It must not know what a record means.

use std::fs::File;
use std::io::Write;

/// Append one record as a single `write` (the line and its newline together, so
/// concurrent appenders never interleave), under an exclusive lock, then sync.
pub fn append_record(f: &mut File, line: &str) -> std::io::Result<()> {
    f.lock()?;
    let r = write_record(f, line);
    let _ = f.unlock();
    r
}

/// Write one record and its newline in a single `write`, then sync (the caller
/// holds the file's lock).
pub fn write_record(f: &mut File, line: &str) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(line.len() + 1);
    buf.extend_from_slice(line.as_bytes());
    buf.push(b'\n');
    f.write_all(&buf).and_then(|_| f.sync_data())
}

/// Write a whole file so that a reader (or a crash) sees the old file or the new
/// one, never a part: a temporary file beside it, synced, then renamed over it.
pub fn write_file_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir =
        path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    let name = path.file_name().ok_or_else(|| std::io::Error::other("not a file name"))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let r = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}
