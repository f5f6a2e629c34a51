//! A run folder on disk: claiming it, writing into it atomically, and reading
//! back the CSV files glance wrote there.

use std::path::{Path, PathBuf};

use glance_core::io::write_atomic;

use crate::{Context, Result, bail};

/// Refuse to write into a folder that already holds results (any of
/// `markers`), unless `force`.
pub fn prepare_dir(dir: &Path, force: bool, markers: &[&str]) -> Result<()> {
    if let Some(marker) = markers.iter().find(|m| dir.join(m).exists())
        && !force
    {
        bail!(
            "{} already holds results ({marker}); pass --resume {} to continue it, --force to replace it, or choose another --out",
            dir.display(),
            dir.display()
        );
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the folder", dir.display()))
}

/// Write `contents` to `dir/name` atomically (see [`write_atomic`]).
pub fn write_file(dir: &Path, name: &str, contents: &[u8]) -> Result<PathBuf> {
    let path = dir.join(name);
    write_atomic(&path, contents).with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(path)
}

/// The data rows of a CSV file of ours, split into fields, after checking its header.
pub fn csv_rows(path: &Path, header_start: &str) -> Result<Vec<Vec<String>>> {
    let text = glance_core::io::read_text(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines();
    if !lines.next().is_some_and(|h| h.starts_with(header_start)) {
        bail!(
            "{}: not a file glance wrote (its header does not start with {header_start:?})",
            path.display()
        );
    }
    Ok(lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect())
}

/// Field `i` of a CSV row read back, parsed; the error names the file and line.
pub fn field<T: std::str::FromStr>(
    path: &Path,
    row: &[String],
    i: usize,
    line: usize,
) -> Result<T> {
    row.get(i).and_then(|v| v.parse().ok()).with_context(|| {
        format!(
            "{}:{}: field {} is missing or not a number",
            path.display(),
            line,
            i + 1
        )
    })
}
