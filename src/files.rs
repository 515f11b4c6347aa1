//! Every file the program opens by name, read or written, goes through here, so
//! that one set of rules holds for all of them (`docs/files.md` lists each path):
//!
//! - **Opening never blocks.** A path is opened with `O_NONBLOCK`, so a FIFO
//!   without a writer (or a reader) cannot hang the process before its kind is
//!   known; then its kind decides.
//! - **A reader accepts only the kind of file it means.** A file a person writes
//!   (a config, a profile, a plan, a checkpoint, a journal, a scenario) must be a
//!   regular file. A capture may also arrive through a pipe (`<(zcat run.gz)`), so
//!   its readers accept a FIFO too, read deliberately: in steps that wait at most
//!   [`POLL_STEP`] and look at the stop flag between them, so SIGINT or SIGTERM
//!   ends the wait at once, and that give up after [`PIPE_IDLE`] without a byte.
//! - **Every read is bounded in bytes**, by what is read, not by what the file
//!   says its size is (`/dev/zero` says 0).
//! - **A writer never replaces what it did not create.** A whole-file output is
//!   written beside its path and put in place by an exclusive link (a new file) or
//!   a rename (an existing regular file, only when asked to replace it and never
//!   one of the command's own inputs). A device or a FIFO at the path is written
//!   into, never replaced, so `/dev/full` fails as a full disk does. A symbolic
//!   link is followed, and the rules hold for what it names.
//!
//! Owns the open, read and write discipline. It must not know what a file means.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long one wait on a pipe lasts before the stop flag is looked at again.
pub const POLL_STEP: Duration = Duration::from_millis(100);
/// How long a pipe may give no byte before its reader gives up.
pub const PIPE_IDLE: Duration = Duration::from_secs(60);

/// What a reader accepts at its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accept {
    /// A regular file only (a file a person wrote, or one the program wrote).
    Regular,
    /// A regular file, or a FIFO read as a stream (a capture from a pipe).
    RegularOrPipe,
}

/// Why a file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The path names the wrong kind of file for this use.
    #[error("{path}: {kind}, not a regular file{hint}")]
    Kind {
        /// The path.
        path: String,
        /// What it is ("a FIFO", "a character device", …).
        kind: &'static str,
        /// What to do instead (may be empty).
        hint: &'static str,
    },
    /// More bytes than the reader takes.
    #[error("{path}: larger than {max} bytes")]
    TooLarge {
        /// The path.
        path: String,
        /// The bound, bytes.
        max: u64,
    },
    /// The output exists and was not to be replaced.
    #[error("{path}: the file exists; give another name")]
    Exists {
        /// The path.
        path: String,
    },
    /// The output is one of the command's inputs.
    #[error("{path}: this is {what}; it is never overwritten")]
    IsInput {
        /// The path.
        path: String,
        /// Which input, in words ("the report's input").
        what: String,
    },
    /// A stop was requested (SIGINT, SIGTERM, SIGHUP) while waiting for data.
    #[error("{path}: interrupted while waiting for data")]
    Interrupted {
        /// The path.
        path: String,
    },
    /// A pipe gave no byte for [`PIPE_IDLE`].
    #[error("{path}: no data for {secs} s from the pipe")]
    Idle {
        /// The path.
        path: String,
        /// The wait, seconds.
        secs: u64,
    },
    /// Any other failure of the operating system.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The error.
        source: io::Error,
    },
}

impl FileError {
    /// What would let the write go on, where known: replacing a file that exists.
    pub fn remedy(&self) -> Option<crate::error::Remedy> {
        matches!(self, FileError::Exists { .. }).then_some(crate::error::Remedy::Replace)
    }

    /// Whether a stop request ended the read.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, FileError::Interrupted { .. })
    }

    /// An error of the operating system while `path` was read or written (a
    /// stop request or an idle pipe seen inside a read is named as such).
    pub fn from_io(path: &Path, source: io::Error) -> FileError {
        // A stop seen inside a pipe read travels as an io::Error: unwrap it.
        if source.get_ref().is_some_and(|e| e.is::<Stopped>()) {
            return FileError::Interrupted { path: path.display().to_string() };
        }
        if source.get_ref().is_some_and(|e| e.is::<IdlePipe>()) {
            return FileError::Idle { path: path.display().to_string(), secs: PIPE_IDLE.as_secs() };
        }
        FileError::Io { path: path.display().to_string(), source }
    }
}

impl From<FileError> for io::Error {
    /// The operating system's own error where there is one (its message names no
    /// path, so a caller's context does not say it twice); the whole message
    /// otherwise.
    fn from(e: FileError) -> io::Error {
        match e {
            FileError::Io { source, .. } => source,
            e => io::Error::other(e.to_string()),
        }
    }
}

#[derive(Debug, thiserror::Error)]
#[error("interrupted while waiting for data")]
struct Stopped;

#[derive(Debug, thiserror::Error)]
#[error("no data from the pipe")]
struct IdlePipe;

/// What a file type is, in words.
fn kind_name(t: &std::fs::FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// An open input: a regular file, or a FIFO read in bounded waits.
pub struct Input {
    file: File,
    pipe: bool,
    last_byte: Instant,
}

impl Input {
    /// Whether the input is a pipe (it can be read once only).
    pub fn is_pipe(&self) -> bool {
        self.pipe
    }

    /// The length a regular file reports (0 for a pipe): a hint for sizing a
    /// buffer, never a bound.
    pub fn size_hint(&self) -> u64 {
        if self.pipe {
            0
        } else {
            self.file.metadata().map(|m| m.len()).unwrap_or(0)
        }
    }
}

impl Read for Input {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if !self.pipe {
            return self.file.read(buf);
        }
        loop {
            if crate::interrupt::requested() {
                return Err(io::Error::other(Stopped));
            }
            if self.last_byte.elapsed() > PIPE_IDLE {
                return Err(io::Error::other(IdlePipe));
            }
            if !poll_readable(&self.file, POLL_STEP)? {
                continue;
            }
            match self.file.read(buf) {
                Ok(n) => {
                    self.last_byte = Instant::now();
                    return Ok(n);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => continue,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

/// A line from standard input (the crew's Enter at a prompt), waited for in
/// [`POLL_STEP`]s that a stop request ends: `Ok(None)` when one was requested,
/// else the line (empty at the input's end). A blocking read would hold a Ctrl-C
/// until the line came.
pub fn stdin_line() -> io::Result<Option<String>> {
    use std::io::BufRead;
    let stdin = io::stdin();
    loop {
        if crate::interrupt::requested() {
            return Ok(None);
        }
        if poll_readable(&stdin, POLL_STEP)? {
            let mut line = String::new();
            stdin.lock().read_line(&mut line)?;
            return Ok(Some(line));
        }
    }
}

/// Wait up to `step` for `f` to be readable (or at its end): whether it is.
fn poll_readable(f: &impl std::os::fd::AsRawFd, step: Duration) -> io::Result<bool> {
    let mut p = libc::pollfd { fd: f.as_raw_fd(), events: libc::POLLIN, revents: 0 };
    // SAFETY: one valid pollfd, for a descriptor the caller holds open.
    let r = unsafe { libc::poll(&mut p, 1, step.as_millis() as libc::c_int) };
    if r < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted { Ok(false) } else { Err(e) };
    }
    Ok(r > 0 && p.revents & (libc::POLLIN | libc::POLLHUP | libc::POLLERR) != 0)
}

/// Set or clear `O_NONBLOCK` on an open file.
fn set_nonblocking(f: &File, on: bool) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    let fd = f.as_raw_fd();
    // SAFETY: fcntl on a descriptor this File owns.
    unsafe {
        let fl = libc::fcntl(fd, libc::F_GETFL);
        if fl < 0 {
            return Err(io::Error::last_os_error());
        }
        let fl = if on { fl | libc::O_NONBLOCK } else { fl & !libc::O_NONBLOCK };
        if libc::fcntl(fd, libc::F_SETFL, fl) < 0 {
            return Err(io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Open `path` for reading without blocking, and accept it only if it is the
/// kind of file `accept` allows.
pub fn open(path: &Path, accept: Accept) -> Result<Input, FileError> {
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| FileError::from_io(path, e))?;
    let t = file.metadata().map_err(|e| FileError::from_io(path, e))?.file_type();
    let pipe = match (t.is_file(), t.is_fifo(), accept) {
        (true, _, _) => false,
        (false, true, Accept::RegularOrPipe) => true,
        _ => {
            let hint = match accept {
                Accept::Regular => "",
                Accept::RegularOrPipe => " or a pipe",
            };
            return Err(FileError::Kind {
                path: path.display().to_string(),
                kind: kind_name(&t),
                hint,
            });
        }
    };
    if !pipe {
        set_nonblocking(&file, false).map_err(|e| FileError::from_io(path, e))?;
    }
    Ok(Input { file, pipe, last_byte: Instant::now() })
}

/// Read all of `path`, at most `max` bytes of it (more is an error, however the
/// file reports its size).
pub fn read(path: &Path, accept: Accept, max: u64) -> Result<Vec<u8>, FileError> {
    let input = open(path, accept)?;
    read_from(path, input, max)
}

/// Read all of an open input, at most `max` bytes.
pub fn read_from(path: &Path, input: Input, max: u64) -> Result<Vec<u8>, FileError> {
    let mut bytes = Vec::new();
    input.take(max + 1).read_to_end(&mut bytes).map_err(|e| FileError::from_io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(FileError::TooLarge { path: path.display().to_string(), max });
    }
    Ok(bytes)
}

/// Read a regular text file of at most `max` bytes.
pub fn read_text(path: &Path, max: u64) -> Result<String, FileError> {
    let bytes = read(path, Accept::Regular, max)?;
    String::from_utf8(bytes).map_err(|e| {
        FileError::from_io(
            path,
            io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text ({e})")),
        )
    })
}

/// Where an output path leads: the path itself, or what its symbolic links name.
fn resolve(path: &Path) -> Result<PathBuf, FileError> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|e| FileError::from_io(path, e))?;
                p = match p.parent() {
                    Some(d) if to.is_relative() => d.join(to),
                    _ => to,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(FileError::from_io(path, io::Error::other("too many levels of symbolic links")))
}

/// The identity of a file (device, inode), if it exists.
fn identity(path: &Path) -> Option<(u64, u64)> {
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// Check before any work that `path` can take a whole-file output: an existing
/// regular file only with `replace`, never one of `inputs` ((name, path) pairs),
/// never a directory. A device or FIFO is written into.
pub fn check_output(path: &Path, replace: bool, inputs: &[(&str, &Path)]) -> Result<(), FileError> {
    let target = resolve(path)?;
    let shown = || path.display().to_string();
    if let Some(id) = identity(&target) {
        for (what, input) in inputs {
            if identity(input) == Some(id) {
                return Err(FileError::IsInput { path: shown(), what: what.to_string() });
            }
        }
    }
    match std::fs::metadata(&target) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => check_writable_dir(path),
        Err(e) => Err(FileError::from_io(path, e)),
        Ok(m) if m.is_file() && !replace => Err(FileError::Exists { path: shown() }),
        Ok(m) if m.is_file() => Ok(()),
        Ok(m) if m.file_type().is_char_device() || m.file_type().is_fifo() => Ok(()),
        Ok(m) => Err(FileError::Kind { path: shown(), kind: kind_name(&m.file_type()), hint: "" }),
    }
}

/// Write a whole output file at `path` (see [`check_output`] for what it may
/// be). A new file appears whole or not at all (written beside it, then linked in
/// place exclusively, so a file that appeared meanwhile is not replaced); an
/// existing regular file is replaced by a rename only with `replace`; a device
/// or a FIFO is written into, and a failed write there is an error.
pub fn write_output(
    path: &Path,
    bytes: &[u8],
    replace: bool,
    inputs: &[(&str, &Path)],
) -> Result<(), FileError> {
    check_output(path, replace, inputs)?;
    let target = resolve(path)?;
    let err = |e| FileError::from_io(path, e);
    if let Ok(m) = std::fs::metadata(&target) {
        if !m.is_file() {
            // A device or a FIFO: written into, never replaced. Not blocking on a
            // FIFO without a reader (ENXIO says so).
            let mut f = OpenOptions::new()
                .write(true)
                .custom_flags(libc::O_NONBLOCK)
                .open(&target)
                .map_err(err)?;
            set_nonblocking(&f, false).map_err(err)?;
            return f.write_all(bytes).and_then(|_| f.flush()).map_err(err);
        }
    }
    let dir = target.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = target.file_name().ok_or_else(|| err(io::Error::other("not a file name")))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let r = (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        if std::fs::symlink_metadata(&target).is_ok() {
            // An existing regular file, to be replaced (checked above).
            return std::fs::rename(&tmp, &target);
        }
        match std::fs::hard_link(&tmp, &target) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Err(e),
            // A file system without hard links: an exclusive create instead.
            Err(_) => {
                let mut f = OpenOptions::new().write(true).create_new(true).open(&target)?;
                f.write_all(bytes).and_then(|_| f.sync_all())
            }
        }
    })();
    let _ = std::fs::remove_file(&tmp);
    match r {
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
            Err(FileError::Exists { path: path.display().to_string() })
        }
        r => r.map_err(err),
    }
}

/// Check that a new file can be made beside `path` (in the directory it names or
/// its symbolic link leads to): one is made there and removed at once.
pub fn check_writable_dir(path: &Path) -> Result<(), FileError> {
    let target = resolve(path)?;
    let dir = target.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let probe = dir.join(format!(".{name}.probe{}", std::process::id()));
    create_new(&probe).map_err(|e| FileError::from_io(path, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Create a new file for writing, failing if anything is at the path already
/// (an exclusive create: two processes cannot both get it).
pub fn create_new(path: &Path) -> io::Result<File> {
    OpenOptions::new().write(true).create_new(true).open(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gc-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn mkfifo(p: &Path) {
        let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid C string.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    }

    #[test]
    fn a_fifo_is_refused_where_a_regular_file_is_meant_without_waiting() {
        let d = tmp("fifo");
        let f = d.join("f");
        mkfifo(&f);
        let t = Instant::now();
        let e = read(&f, Accept::Regular, 1 << 20).unwrap_err();
        assert!(matches!(e, FileError::Kind { kind: "a FIFO", .. }), "{e}");
        assert!(t.elapsed() < Duration::from_secs(2));
    }

    #[test]
    fn a_pipe_is_read_whole_and_bounded() {
        let d = tmp("pipe");
        let f = d.join("f");
        mkfifo(&f);
        let g = f.clone();
        let w = std::thread::spawn(move || {
            let mut o = OpenOptions::new().write(true).open(&g).unwrap();
            o.write_all(&[b'x'; 5000]).unwrap();
        });
        let bytes = read(&f, Accept::RegularOrPipe, 10_000).unwrap();
        w.join().unwrap();
        assert_eq!(bytes.len(), 5000);
        let g = f.clone();
        let w = std::thread::spawn(move || {
            let mut o = OpenOptions::new().write(true).open(&g).unwrap();
            let _ = o.write_all(&[b'x'; 5000]);
        });
        let e = read(&f, Accept::RegularOrPipe, 100).unwrap_err();
        w.join().unwrap();
        assert!(matches!(e, FileError::TooLarge { max: 100, .. }), "{e}");
    }

    #[test]
    fn a_read_is_bounded_by_what_is_read_not_by_the_size_the_file_reports() {
        // A regular file growing past the bound is cut at the bound: the bound
        // is on bytes read (a /dev/zero reports size 0 and is refused by kind).
        let d = tmp("bound");
        let f = d.join("big");
        std::fs::write(&f, vec![b'a'; 2000]).unwrap();
        assert!(matches!(read(&f, Accept::Regular, 1000), Err(FileError::TooLarge { .. })));
        assert_eq!(read(&f, Accept::Regular, 2000).unwrap().len(), 2000);
    }

    #[test]
    fn an_output_never_replaces_an_existing_file_an_input_or_a_symlinks_target_unasked() {
        let d = tmp("out");
        let a = d.join("a");
        write_output(&a, b"one", false, &[]).unwrap();
        assert!(matches!(write_output(&a, b"two", false, &[]), Err(FileError::Exists { .. })));
        assert_eq!(std::fs::read(&a).unwrap(), b"one");
        write_output(&a, b"two", true, &[]).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"two");
        let e = write_output(&a, b"three", true, &[("capture", &a)]).unwrap_err();
        assert!(matches!(e, FileError::IsInput { .. }), "{e}");
        assert_eq!(std::fs::read(&a).unwrap(), b"two");
        // A symlink stays a symlink; what it names follows the same rules.
        let l = d.join("link");
        std::os::unix::fs::symlink("a", &l).unwrap();
        assert!(matches!(write_output(&l, b"x", false, &[]), Err(FileError::Exists { .. })));
        write_output(&l, b"four", true, &[]).unwrap();
        assert!(std::fs::symlink_metadata(&l).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read(&a).unwrap(), b"four");
        // A directory is refused; no temporary file is left behind.
        assert!(matches!(write_output(&d, b"x", true, &[]), Err(FileError::Kind { .. })));
        let names: Vec<_> =
            std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn a_fifo_output_is_written_into_not_replaced() {
        let d = tmp("fifoout");
        let f = d.join("f");
        mkfifo(&f);
        // No reader: an error at once, not a hang, and the FIFO stays.
        assert!(write_output(&f, b"x", false, &[]).is_err());
        assert!(std::fs::metadata(&f).unwrap().file_type().is_fifo());
    }

    #[test]
    fn a_device_is_refused_as_input_and_written_into_as_output() {
        let null = Path::new("/dev/null");
        let e = read(null, Accept::RegularOrPipe, 10).unwrap_err();
        assert!(matches!(e, FileError::Kind { kind: "a character device", .. }), "{e}");
        write_output(null, b"x", false, &[]).unwrap();
        assert!(std::fs::metadata(null).unwrap().file_type().is_char_device());
    }
}
