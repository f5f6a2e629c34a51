//! Reading and writing files safely: bounded reads of text a user gives us,
//! and atomic writes that never leave half a file.

use std::io::{Read as _, Write as _};
use std::path::Path;

/// The largest text file read (maps, rules, configurations, Q-tables, CSV files of ours).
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

/// Write `path` through a temporary file beside it, flushed to disk before the
/// rename, so that a reader never sees half a file and a crash leaves the old one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    if let Some(parent) = path.parent()
        && let Ok(d) = std::fs::File::open(parent)
    {
        let _ = d.sync_all();
    }
    Ok(())
}
