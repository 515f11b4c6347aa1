//! The survey journal: reading it line by line (duplicates, tears, bad bytes),
//! appending to it durably, holding its lock.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::*;

/// What a journal holds.
#[derive(Debug, Default)]
pub struct Journal {
    /// The trusted entries, each once.
    pub entries: Vec<Entry>,
    /// Failed measurements recorded.
    pub failures: Vec<Failure>,
    /// Lines that are not entries: (line number, why); never trusted.
    pub bad_lines: Vec<(usize, String)>,
    /// A torn last line (a power cut mid-write), moved aside to this file.
    pub torn_saved_to: Option<PathBuf>,
}

/// Read a journal; a torn last line (no newline) is moved to `JOURNAL.torn` and cut
/// off so that appending goes on cleanly. Nothing is deleted.
pub fn read_journal(path: &Path, repair: bool) -> Result<Journal, crate::error::InputError> {
    use crate::files::{self, Accept, FileError};
    let mut j = Journal::default();
    let bytes = match files::read(path, Accept::Regular, MAX_JOURNAL_BYTES) {
        Ok(b) => b,
        Err(FileError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            return Ok(j)
        }
        Err(e) => return Err(format!("journal {e}").into()),
    };
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None => 0,
    };
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    let mut take = |j: &mut Journal, lineno: usize, line: &[u8]| -> Result<(), String> {
        if line.len() > MAX_JOURNAL_LINE {
            return Err(format!("line of {} bytes (at most {MAX_JOURNAL_LINE})", line.len()));
        }
        let text = std::str::from_utf8(line).map_err(|e| {
            format!("not UTF-8 text at byte {} of the line: not trusted", e.valid_up_to())
        })?;
        let text = text.strip_suffix('\r').unwrap_or(text);
        if text.trim().is_empty() {
            return Ok(());
        }
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format!("not trusted: {e}"))?;
        match v.get("schema").and_then(|s| s.as_str()) {
            Some(ENTRY_SCHEMA) => {
                let e: Entry =
                    serde_json::from_value(v).map_err(|e| format!("not trusted: {e}"))?;
                e.check().map_err(|why| format!("not trusted: {why}"))?;
                let key = if e.id.is_empty() {
                    format!("{}#{}", e.station, e.repeat)
                } else {
                    e.id.clone()
                };
                let pair = format!("{}#{}", e.station, e.repeat);
                if let Some(first) = seen.get(&key).or_else(|| seen.get(&pair)) {
                    return Err(format!(
                        "a duplicate of line {first} (station {} repeat {}): counted once",
                        e.station, e.repeat
                    ));
                }
                seen.insert(key, lineno);
                seen.insert(pair, lineno);
                j.entries.push(e);
                Ok(())
            }
            Some(FAILURE_SCHEMA) => {
                let f: Failure =
                    serde_json::from_value(v).map_err(|e| format!("not trusted: {e}"))?;
                j.failures.push(f);
                Ok(())
            }
            _ => Err("not a survey entry".into()),
        }
    };
    for (i, line) in bytes[..complete].split(|&b| b == b'\n').enumerate() {
        if let Err(why) = take(&mut j, i + 1, line) {
            j.bad_lines.push((i + 1, why));
        }
    }
    if complete < bytes.len() {
        let lineno = bytes[..complete].iter().filter(|&&b| b == b'\n').count() + 1;
        torn_tail(&mut j, path, &bytes[complete..], lineno, complete, repair, &mut take)?;
    }
    Ok(j)
}

/// Judges one journal line (line number, bytes) into the journal.
type LineReader<'a> = dyn FnMut(&mut Journal, usize, &[u8]) -> Result<(), String> + 'a;

/// The last line of a journal, without its newline: kept if it is a whole record
/// (its newline written back in `repair`), else reported and (in `repair`) moved to
/// `JOURNAL.torn` and cut off.
fn torn_tail(
    j: &mut Journal,
    path: &Path,
    torn: &[u8],
    lineno: usize,
    complete: usize,
    repair: bool,
    take: &mut LineReader<'_>,
) -> Result<(), crate::error::InputError> {
    // A record whose newline alone was lost is whole: it is kept.
    let before = j.entries.len() + j.failures.len();
    let kept = take(j, lineno, torn).is_ok() && j.entries.len() + j.failures.len() > before;
    if kept {
        j.bad_lines.push((lineno, "a complete record without its newline: kept".into()));
        if repair {
            let mut f = OpenOptions::new().append(true).open(path).map_err(|e| e.to_string())?;
            f.write_all(b"\n").and_then(|_| f.sync_all()).map_err(|e| e.to_string())?;
        }
    } else {
        j.bad_lines.push((
            lineno,
            format!("torn line of {} bytes (a power cut mid-write): not trusted", torn.len()),
        ));
        if repair {
            let aside = path.with_extension("torn");
            let mut f =
                OpenOptions::new().create(true).append(true).open(&aside).map_err(|e| {
                    format!("cannot save the torn line to {}: {e}", aside.display())
                })?;
            f.write_all(torn)
                .and_then(|_| f.write_all(b"\n"))
                .and_then(|_| f.sync_all())
                .map_err(|e| e.to_string())?;
            let f = OpenOptions::new().write(true).open(path).map_err(|e| e.to_string())?;
            f.set_len(complete as u64).and_then(|_| f.sync_all()).map_err(|e| e.to_string())?;
            j.torn_saved_to = Some(aside);
        }
    }
    Ok(())
}

/// Append one record (an entry or a failure) to the journal, held open and locked
/// by this survey, in one write, synced to disk before returning.
pub fn append<T: Serialize>(
    journal: &mut std::fs::File,
    path: &Path,
    record: &T,
) -> Result<String, crate::error::InputError> {
    let line = serde_json::to_string(record).map_err(|e| e.to_string())?;
    if crate::durable::write_record(journal, &line)
        .map_err(|err| format!("cannot append to journal {}: {err}", path.display()))?
    {
        tracing::warn!(journal = %path.display(), "the journal's last line had no newline: closed it before this entry");
    }
    Ok(line)
}

/// Open the journal for this survey: appended to, and locked for the survey's
/// whole run so a second survey of the same journal refuses at once.
pub fn open_journal(
    path: &Path,
    plan_path: &Path,
) -> Result<std::fs::File, crate::error::InputError> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    if same(path, plan_path) {
        return Err(format!(
            "the journal {} is the plan itself: name another file",
            path.display()
        )
        .into());
    }
    if path.exists() && !path.is_file() {
        return Err(format!("journal {}: not a regular file", path.display()).into());
    }
    let f = OpenOptions::new()
        .create(true)
        .read(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("journal {}: {e}", path.display()))?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => Err(format!(
            "journal {} is in use by another survey: wait for it to finish",
            path.display()
        )
        .into()),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(format!("journal {}: cannot lock it: {e}", path.display()).into())
        }
    }
}
