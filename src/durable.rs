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
/// Returns whether a last line without its newline was closed first.
pub fn append_record(f: &mut File, line: &str) -> std::io::Result<bool> {
    f.lock()?;
    let r = write_record(f, line);
    let _ = f.unlock();
    r
}

/// Write one record and its newline in a single `write`, then sync (the caller
/// holds the file's lock). A write that fails part way (a full disk, a file-size
/// limit) is undone: the file is cut back to its length before, so the next
/// record does not join a partial line. A file whose last line has no newline
/// (left so by something else) gets one first, so this record stands on its own
/// line. Returns whether that repair was made.
pub fn write_record(f: &mut File, line: &str) -> std::io::Result<bool> {
    use std::io::{Seek, SeekFrom};
    let before = f.metadata().ok().filter(|m| m.is_file()).map(|m| m.len());
    let mut repaired = false;
    let mut buf = Vec::with_capacity(line.len() + 2);
    if let Some(len) = before.filter(|&l| l > 0) {
        let mut last = [0u8; 1];
        if std::os::unix::fs::FileExt::read_at(f, &mut last, len - 1).ok() == Some(1)
            && last[0] != b'\n'
        {
            buf.push(b'\n');
            repaired = true;
        }
    }
    buf.extend_from_slice(line.as_bytes());
    buf.push(b'\n');
    let r = f.write_all(&buf).and_then(|_| f.sync_data());
    if let (Err(_), Some(len)) = (&r, before) {
        let _ = f.set_len(len);
        let _ = f.seek(SeekFrom::Start(len));
    }
    r.map(|_| repaired)
}
