//! Reading and writing files safely: bounded reads of text a user gives us,
//! and atomic writes that never leave half a file.
//!
//! Every file glance writes goes through [`write_atomic_with`]: the bytes go
//! to a temporary file beside the target whose name is unique to the process
//! and the call (`.NAME.PID.N.tmp`), flushed to disk, then renamed over the
//! target. On any error the temporary file is removed and the target is left
//! as it was, so a full disk never leaves a truncated file, and two processes
//! never share a temporary file.

use std::io::{Read as _, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The largest text file read (maps, rules, configurations, Q-tables: files a user writes).
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// Read a UTF-8 text file of at most [`MAX_TEXT_BYTES`]; the error says why not.
pub fn read_text(path: &Path) -> std::io::Result<String> {
    let file = std::fs::File::open(path)?;
    let mut text = String::new();
    let read = file.take(MAX_TEXT_BYTES + 1).read_to_string(&mut text);
    match read {
        Ok(n) if n as u64 > MAX_TEXT_BYTES => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than the {MAX_TEXT_BYTES} bytes a text file may have"),
        )),
        Ok(_) => Ok(text),
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not UTF-8 text",
        )),
        Err(e) => Err(e),
    }
}

/// Read a UTF-8 text file glance wrote itself (its results: CSV, JSON), of any size.
pub fn read_own_text(path: &Path) -> std::io::Result<String> {
    let mut text = String::new();
    match std::fs::File::open(path)?.read_to_string(&mut text) {
        Ok(_) => Ok(text),
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not UTF-8 text",
        )),
        Err(e) => Err(e),
    }
}

/// Calls of [`write_atomic_with`] so far in this process: part of each temporary name.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Bytes that writes may still put on disk before they fail as a full disk
/// would; `u64::MAX` (the default) for no limit. See [`fail_writes_after`].
static WRITE_BUDGET: AtomicU64 = AtomicU64::new(u64::MAX);

/// Make every later write of this process fail with "no space left on device"
/// once `bytes` more bytes have been written (`None`: no limit again). This is
/// the write function's injection point for the disk-full tests; nothing but
/// a test calls it.
pub fn fail_writes_after(bytes: Option<u64>) {
    WRITE_BUDGET.store(bytes.unwrap_or(u64::MAX), Ordering::SeqCst);
}

/// The bytes writes may still put on disk before they fail (see
/// [`fail_writes_after`]); `None` when there is no limit.
pub fn writes_left() -> Option<u64> {
    let b = WRITE_BUDGET.load(Ordering::SeqCst);
    (b != u64::MAX).then_some(b)
}

/// A writer that spends [`WRITE_BUDGET`].
struct Budgeted<W>(W);

impl<W: Write> Write for Budgeted<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut granted = buf.len() as u64;
        let reserved = WRITE_BUDGET.fetch_update(Ordering::SeqCst, Ordering::SeqCst, |b| {
            if b == u64::MAX {
                return None;
            }
            granted = granted.min(b);
            Some(b - granted)
        });
        match reserved {
            Err(_) => self.0.write(buf),
            Ok(_) if granted == 0 => Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                "No space left on device (os error 28)",
            )),
            Ok(_) => {
                let n = usize::try_from(granted).unwrap_or(buf.len());
                self.0.write_all(&buf[..n])?;
                Ok(n)
            }
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// Is `name` the name of one of [`write_atomic_with`]'s temporary files?
pub fn is_temp_name(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// The temporary file beside `path` for this process and call.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Write `path` through a temporary file beside it (unique to this process
/// and call), flushed to disk before the rename, so that a reader never sees
/// half a file and a crash or a full disk leaves the old one. On error the
/// temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// [`write_atomic`] for a writer that streams: `fill` writes the file's bytes
/// into the (buffered) temporary file.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = temp_path(path);
    let result = (|| {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        let mut w = std::io::BufWriter::new(Budgeted(file));
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.0.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    if let Some(parent) = path.parent()
        && let Ok(d) = std::fs::File::open(parent)
    {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_unique_per_call_and_carry_the_pid() {
        let a = temp_path(Path::new("/x/metrics.csv"));
        let b = temp_path(Path::new("/x/metrics.csv"));
        assert_ne!(a, b);
        let name = a.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.contains(&std::process::id().to_string()), "{name}");
        assert!(is_temp_name(&name));
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.png");
        write_atomic(&path, b"old").unwrap();
        let err = write_atomic_with(&path, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "disk full");
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("curve.png")]);
    }
}
