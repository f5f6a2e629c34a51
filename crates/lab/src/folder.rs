//! A run folder on disk: one guarded thing that every command uses.
//!
//! Two kinds of command touch a folder: those that **make** one (`train`,
//! `reproduce`, `experiment …`, `sweep`, `sweep --merge`: [`RunFolder::make`]
//! and [`RunFolder::resume`]) and those that **add** derived files to an
//! existing one (`report`, `replay --out` inside it, `aliasing`:
//! [`RunFolder::add`]). Each holds the folder's lock while it writes:
//!
//! - `.glance/lock`, created atomically (written to a temporary file, then
//!   hard-linked to its name, which fails if the name exists: `O_EXCL`
//!   semantics that hold on network file systems), holds the host, PID and
//!   command of its holder. A second process is refused at once, naming the
//!   holder; a lock of this host whose PID is dead is stale and taken over; a
//!   lock of another host is never broken (the message says how to remove it
//!   by hand). The lock is removed when the [`RunFolder`] is dropped, on every
//!   path out of a command, errors included.
//! - `.glance/manifest.toml` records which command made the folder, the
//!   SHA-256 of its configuration and of every input file (map, rules, sweep
//!   file, configuration file); `--resume` refuses a changed input.
//! - `.glance/files` lists every file glance wrote into the folder (one
//!   relative path a line, appended as they are written); `--force` removes
//!   exactly those, and refuses a folder holding any other file.
//!
//! Every file is written atomically ([`write_file`], [`write_with`]).

use std::collections::HashSet;
use std::io::{BufRead as _, Read as _, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use glance_core::io::{is_temp_name, write_atomic, write_atomic_with};
use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use crate::{Context, LabError, Result, bail};

/// The folder inside a run folder that holds glance's own records.
pub const META_DIR: &str = ".glance";
/// The lock file, in [`META_DIR`].
pub const LOCK_FILE: &str = "lock";
/// The manifest, in [`META_DIR`].
pub const MANIFEST_FILE: &str = "manifest.toml";
/// The list of files glance wrote, in [`META_DIR`].
pub const FILES_LOG: &str = "files";

// ---------------------------------------------------------------- the lock

/// Who holds a lock.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Holder {
    pub host: String,
    pub pid: u32,
    pub command: String,
}

impl Holder {
    fn me(command: &str) -> Holder {
        Holder {
            host: host_name(),
            pid: std::process::id(),
            command: command.replace(['\n', '\r'], " "),
        }
    }

    fn text(&self) -> String {
        format!(
            "host={}\npid={}\ncommand={}\n",
            self.host, self.pid, self.command
        )
    }

    /// Read a lock file's text (`None`: not a lock glance wrote).
    pub fn parse(text: &str) -> Option<Holder> {
        let mut host = None;
        let mut pid = None;
        let mut command = String::new();
        for line in text.lines() {
            match line.split_once('=') {
                Some(("host", v)) => host = Some(v.to_string()),
                Some(("pid", v)) => pid = v.parse().ok(),
                Some(("command", v)) => command = v.to_string(),
                _ => {}
            }
        }
        Some(Holder {
            host: host?,
            pid: pid?,
            command,
        })
    }
}

/// This machine's host name.
pub fn host_name() -> String {
    #[cfg(unix)]
    {
        let mut buf = [0u8; 256];
        // SAFETY: the buffer is valid for its length; gethostname writes at most that.
        let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
        if r == 0 {
            let end = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
            let name = String::from_utf8_lossy(&buf[..end]).into_owned();
            if !name.is_empty() {
                return name;
            }
        }
    }
    std::env::var("HOSTNAME")
        .or_else(|_| std::env::var("COMPUTERNAME"))
        .unwrap_or_else(|_| "unknown-host".into())
}

/// Is process `pid` of this host alive? (Unknown counts as alive.)
pub fn pid_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(p) = libc::pid_t::try_from(pid) else {
            return true;
        };
        if p <= 0 {
            return true;
        }
        // SAFETY: signal 0 only checks that the process exists; nothing is sent.
        let r = unsafe { libc::kill(p, 0) };
        if r == 0 {
            return true;
        }
        std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// A held lock on a folder; dropping it releases the lock.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
    token: String,
}

impl Drop for Lock {
    fn drop(&mut self) {
        // Only our own lock is removed (never one that replaced it).
        if std::fs::read_to_string(&self.path).is_ok_and(|t| t == self.token) {
            let _ = std::fs::remove_file(&self.path);
        }
        if let Some(meta) = self.path.parent() {
            // Removed only when empty: an adder's lock in a folder without a manifest.
            let _ = std::fs::remove_dir(meta);
        }
    }
}

/// Claim `dir`'s lock for `command` (the folder must exist).
pub fn lock(dir: &Path, command: &str) -> Result<Lock> {
    let meta = dir.join(META_DIR);
    std::fs::create_dir_all(&meta)
        .with_context(|| format!("{}: cannot create the folder", meta.display()))?;
    let path = meta.join(LOCK_FILE);
    let me = Holder::me(command);
    let token = me.text();
    for _ in 0..8 {
        // The lock appears whole or not at all: written aside, then linked to its name.
        let tmp = meta.join(format!(
            ".lock.{}.{}.tmp",
            std::process::id(),
            unique_counter()
        ));
        write_atomic(&tmp, token.as_bytes())
            .with_context(|| format!("{}: cannot write", tmp.display()))?;
        let linked = std::fs::hard_link(&tmp, &path);
        let _ = std::fs::remove_file(&tmp);
        match linked {
            Ok(()) => return Ok(Lock { path, token }),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => {
                return Err::<Lock, _>(LabError::Io(e))
                    .with_context(|| format!("{}: cannot create the lock", path.display()));
            }
        }
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue; // released meanwhile: try again
        };
        let Some(holder) = Holder::parse(&text) else {
            bail!(
                "{}: is locked by {}, which cannot be read; if no glance works on this folder, remove it by hand: rm {}",
                dir.display(),
                path.display(),
                path.display()
            );
        };
        if holder.host != me.host {
            bail!(
                "{}: in use by `{}` (PID {} on host {}); this host cannot tell whether it still runs. Wait for it to finish, or, if it is gone, remove the lock by hand: rm {}",
                dir.display(),
                holder.command,
                holder.pid,
                holder.host,
                path.display()
            );
        }
        if holder.pid == me.pid || pid_alive(holder.pid) {
            bail!(
                "{}: in use by `{}` (PID {} on this host); wait for it to finish, or choose another folder",
                dir.display(),
                holder.command,
                holder.pid
            );
        }
        take_over_stale(&path, &text);
    }
    bail!(
        "{}: cannot claim the lock {} (it keeps changing hands)",
        dir.display(),
        path.display()
    )
}

/// Remove the stale lock at `path` if it still holds `stale` (another process
/// may have taken it over and locked again meanwhile).
fn take_over_stale(path: &Path, stale: &str) {
    let aside = path.with_file_name(format!(
        ".lock.stale.{}.{}.tmp",
        std::process::id(),
        unique_counter()
    ));
    if std::fs::rename(path, &aside).is_err() {
        return;
    }
    let moved = std::fs::read_to_string(&aside).unwrap_or_default();
    if moved != stale {
        // A live lock of a process that took over first: put it back.
        let _ = std::fs::hard_link(&aside, path);
    }
    let _ = std::fs::remove_file(&aside);
}

fn unique_counter() -> u64 {
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

// ---------------------------------------------------------------- the manifest

/// An input file of a run, by its role (`map`, `rules`, `config`, `sweep`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Input {
    pub role: String,
    /// As given (relative to the working folder), or relative to the run folder.
    pub path: String,
    pub sha256: String,
}

/// What a folder was made from and by which command: `.glance/manifest.toml`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// The maker: `train`, `reproduce`, `experiment learners`, `sweep`, ….
    pub maker: String,
    /// The command line that made it.
    pub command: String,
    /// The glance version that made it.
    pub glance: String,
    /// SHA-256 of the folder's record of its configuration (`record`, inside the folder).
    pub record: String,
    pub record_sha256: String,
    /// Every input file, hashed.
    #[serde(default)]
    pub inputs: Vec<Input>,
}

/// The lowercase hex SHA-256 of a file's bytes (read streaming).
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file
            .read(&mut buf)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hex(&hasher.finalize()))
}

/// The lowercase hex SHA-256 of bytes.
pub fn sha256(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The input files of a configuration: its map file (unless built in) and rules file.
pub fn config_inputs(config: &glance_core::config::Config) -> Result<Vec<Input>> {
    let mut out = Vec::new();
    if glance_world::builtin(&config.map).is_none() {
        out.push(input("map", Path::new(&config.map))?);
    }
    if !config.rules.is_empty() {
        out.push(input("rules", Path::new(&config.rules))?);
    }
    Ok(out)
}

/// An input file, hashed now.
pub fn input(role: &str, path: &Path) -> Result<Input> {
    Ok(Input {
        role: role.to_string(),
        path: path.display().to_string(),
        sha256: sha256_file(path)?,
    })
}

impl Manifest {
    /// Read `dir/.glance/manifest.toml`, if there is one.
    pub fn read(dir: &Path) -> Result<Option<Manifest>> {
        let path = dir.join(META_DIR).join(MANIFEST_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = glance_core::io::read_text(&path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        Manifest::parse(&path.display().to_string(), &text).map(Some)
    }

    /// Parse a manifest's text; `name` names it in the error.
    pub fn parse(name: &str, text: &str) -> Result<Manifest> {
        toml::from_str(text).map_err(|e| {
            LabError::Refused(format!(
                "{name}: not a manifest glance wrote: {}",
                e.message()
            ))
        })
    }

    fn write(&self, dir: &Path) -> Result<()> {
        let text = toml::to_string(self)
            .map_err(|e| LabError::Refused(format!("cannot write the manifest: {e}")))?;
        let path = dir.join(META_DIR).join(MANIFEST_FILE);
        write_atomic(&path, text.as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))
    }

    /// Refuse when an input or the folder's record changed since the run started.
    pub fn check_unchanged(&self, dir: &Path) -> Result<()> {
        let record = dir.join(&self.record);
        let now = sha256_file(&record).with_context(|| {
            format!(
                "{}: the run's {} is gone; it cannot be resumed",
                dir.display(),
                self.record
            )
        })?;
        if now != self.record_sha256 {
            bail!(
                "{}: the configuration changed since the run started (sha256 {} then, {now} now); resume with the configuration it started with, or start a new run",
                record.display(),
                self.record_sha256
            );
        }
        for i in &self.inputs {
            let path = Path::new(&i.path);
            let now = sha256_file(path).with_context(|| {
                format!(
                    "{}: the run's {} file is gone; restore it to resume",
                    i.path, i.role
                )
            })?;
            if now != i.sha256 {
                bail!(
                    "{}: the {} file changed since the run started (sha256 {} then, {now} now); a resumed run would be half one {} and half another: restore it, or start a new run",
                    i.path,
                    i.role,
                    i.sha256,
                    i.role
                );
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------- files written

/// A folder a command holds, and the files it wrote there.
struct Active {
    root: PathBuf,
    written: HashSet<String>,
    log: Option<std::fs::File>,
}

/// The folders held by this process.
static ACTIVE: Mutex<Vec<Active>> = Mutex::new(Vec::new());

/// Note that glance wrote `path`: appended to the files log of the folder held that contains it.
pub fn record(path: &Path) {
    let mut active = ACTIVE.lock().unwrap_or_else(|e| e.into_inner());
    for a in active.iter_mut() {
        let Ok(rel) = path.strip_prefix(&a.root) else {
            continue;
        };
        let rel = rel.to_string_lossy().replace('\\', "/");
        if !rel.is_empty() && !rel.starts_with(META_DIR) && a.written.insert(rel.clone()) {
            if let Some(log) = &mut a.log {
                let _ = log.write_all(format!("{rel}\n").as_bytes());
            }
        }
    }
}

/// The files glance wrote into `dir`, from its files log.
fn logged(dir: &Path) -> HashSet<String> {
    let Ok(f) = std::fs::File::open(dir.join(META_DIR).join(FILES_LOG)) else {
        return HashSet::new();
    };
    std::io::BufReader::new(f)
        .lines()
        .map_while(|l| l.ok())
        .filter(|l| !l.is_empty())
        .collect()
}

/// Every file below `dir` (relative paths, `/`-separated), [`META_DIR`] left out.
fn all_files(dir: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let here = dir.join(&rel);
        let entries =
            std::fs::read_dir(&here).with_context(|| format!("{}: cannot list", here.display()))?;
        for e in entries {
            let e = e.with_context(|| format!("{}: cannot list", here.display()))?;
            let name = rel.join(e.file_name());
            if rel.as_os_str().is_empty() && e.file_name() == META_DIR {
                continue;
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(name);
            } else {
                out.push(name.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Remove every file glance wrote in `dir` (and the folders left empty),
/// after checking that it holds no other file.
fn clean(dir: &Path) -> Result<()> {
    let ours = logged(dir);
    let files = all_files(dir)?;
    let glance_wrote = |f: &str| {
        let name = f.rsplit('/').next().unwrap_or(f);
        ours.contains(f) || is_temp_name(name) || name == glance_core::checkpoint::CHECKPOINT_FILE
    };
    let foreign: Vec<&String> = files.iter().filter(|f| !glance_wrote(f)).collect();
    if let Some(first) = foreign.first() {
        bail!(
            "{}: holds {} file(s) glance did not write (such as {first}); --force never deletes them: move them away, or choose another --out",
            dir.display(),
            foreign.len()
        );
    }
    for f in &files {
        let p = dir.join(f);
        std::fs::remove_file(&p).with_context(|| format!("{}: cannot remove", p.display()))?;
    }
    // Folders left empty, deepest first.
    let mut dirs: Vec<PathBuf> = files
        .iter()
        .flat_map(|f| Path::new(f).ancestors().skip(1).map(Path::to_path_buf))
        .filter(|d| !d.as_os_str().is_empty())
        .collect::<HashSet<_>>()
        .into_iter()
        .collect();
    dirs.sort_by_key(|d| std::cmp::Reverse(d.components().count()));
    for d in dirs {
        let _ = std::fs::remove_dir(dir.join(d));
    }
    let log = dir.join(META_DIR).join(FILES_LOG);
    let _ = std::fs::remove_file(log);
    Ok(())
}

// ---------------------------------------------------------------- the folder

/// What a maker claims a folder with.
#[derive(Clone, Debug)]
pub struct Claim {
    /// The maker: `train`, `reproduce`, `experiment learners`, `sweep`, ….
    pub maker: String,
    /// The command line (for the lock and the manifest).
    pub command: String,
    /// Replace what the folder holds (only files glance wrote).
    pub force: bool,
    /// The name, inside the folder, of the file that records the configuration.
    pub record: String,
    /// That file's contents: the maker writes it at once.
    pub record_text: String,
    /// The input files.
    pub inputs: Vec<Input>,
}

/// A folder this process holds: its lock, and the files log it writes to.
/// Dropping it releases the folder.
#[derive(Debug)]
pub struct RunFolder {
    dir: PathBuf,
    _lock: Lock,
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        let mut active = ACTIVE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = active.iter().position(|a| a.root == self.dir) {
            active.remove(i);
        }
    }
}

/// The folder's entries other than [`META_DIR`].
fn is_empty_but_meta(dir: &Path) -> Result<bool> {
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))?;
    for e in entries {
        let e = e.with_context(|| format!("{}: cannot list", dir.display()))?;
        if e.file_name() != META_DIR {
            return Ok(false);
        }
    }
    Ok(true)
}

impl RunFolder {
    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn hold(dir: &Path, lock: Lock, fresh_log: bool) -> Result<RunFolder> {
        let log_path = dir.join(META_DIR).join(FILES_LOG);
        let written = if fresh_log {
            let _ = std::fs::remove_file(&log_path);
            HashSet::new()
        } else {
            logged(dir)
        };
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .with_context(|| format!("{}: cannot write", log_path.display()))?;
        ACTIVE
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(Active {
                root: dir.to_path_buf(),
                written,
                log: Some(log),
            });
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            _lock: lock,
        })
    }

    /// Claim `dir` for a new run of `claim.maker`: created if need be, locked,
    /// refused if it holds another maker's folder or results (unless
    /// `force`, which removes the files glance wrote there and refuses a
    /// folder holding others), then recorded in its manifest.
    pub fn make(dir: &Path, claim: &Claim) -> Result<RunFolder> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        let lock = lock(dir, &claim.command)?;
        match Manifest::read(dir)? {
            Some(m) if !is_empty_but_meta(dir)? => {
                if !claim.force {
                    if m.maker != claim.maker {
                        bail!(
                            "{}: was made by `glance {}` ({}); `glance {}` will not write into it: choose another --out, or --force to replace it",
                            dir.display(),
                            m.maker,
                            m.command,
                            claim.maker
                        );
                    }
                    bail!(
                        "{} already holds results (of `{}`); pass --resume {} to continue it, --force to replace it, or choose another --out",
                        dir.display(),
                        m.command,
                        dir.display()
                    );
                }
                clean(dir)?;
            }
            Some(_) => clean(dir)?,
            None => {
                if !is_empty_but_meta(dir)? {
                    let files = all_files(dir)?;
                    bail!(
                        "{}: holds {} file(s) glance did not record (such as {}; no {META_DIR}/{MANIFEST_FILE}); glance makes runs only in a new or empty folder or one it made: choose another --out, or move them away",
                        dir.display(),
                        files.len(),
                        files.first().map_or("a folder", String::as_str)
                    );
                }
            }
        }
        let manifest = Manifest {
            maker: claim.maker.clone(),
            command: claim.command.clone(),
            glance: env!("CARGO_PKG_VERSION").to_string(),
            record: claim.record.clone(),
            record_sha256: sha256(claim.record_text.as_bytes()),
            inputs: claim.inputs.clone(),
        };
        manifest.write(dir)?;
        let folder = RunFolder::hold(dir, lock, true)?;
        write_file(dir, &claim.record, claim.record_text.as_bytes())?;
        Ok(folder)
    }

    /// Claim `dir` to continue the run of `maker` there: locked, refused if
    /// another maker made it or an input changed since it started (a folder
    /// without a manifest, made by an older glance or through the library,
    /// is continued under the lock without that check).
    pub fn resume(dir: &Path, maker: &str, command: &str) -> Result<RunFolder> {
        if !dir.is_dir() {
            bail!("{}: no such folder to resume", dir.display());
        }
        let lock = lock(dir, command)?;
        // A folder without a manifest (an older glance, the library) has nothing to compare with.
        if let Some(m) = Manifest::read(dir)? {
            if m.maker != maker {
                bail!(
                    "{}: was made by `glance {}` ({}), not by `glance {maker}`; resume it with `glance {} --resume {}`",
                    dir.display(),
                    m.maker,
                    m.command,
                    m.maker,
                    dir.display()
                );
            }
            m.check_unchanged(dir)?;
        }
        RunFolder::hold(dir, lock, false)
    }

    /// Claim the folder `dir` belongs to (the nearest one up with a
    /// manifest, else `dir`) to add derived files to it.
    pub fn add(dir: &Path, command: &str) -> Result<RunFolder> {
        if !dir.is_dir() {
            bail!("{}: no such folder", dir.display());
        }
        let root = dir
            .ancestors()
            .find(|d| d.join(META_DIR).join(MANIFEST_FILE).is_file())
            .unwrap_or(dir);
        let lock = lock(root, command)?;
        RunFolder::hold(root, lock, false)
    }
}

/// Refuse an output path that is one of the command's inputs (`flag` names it).
pub fn refuse_output_onto_input(flag: &str, out: &Path, inputs: &[&Path]) -> Result<()> {
    let canon = |p: &Path| -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let parent = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.canonicalize().ok()?,
            _ => std::env::current_dir().ok()?,
        };
        Some(parent.join(p.file_name()?))
    };
    let out_c = canon(out);
    for input in inputs {
        if out == *input || (out_c.is_some() && out_c == canon(input)) {
            bail!(
                "{flag} {}: is an input of this command; it would be overwritten: write elsewhere",
                out.display()
            );
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- writing and reading

/// Write `contents` to `dir/name` atomically (see [`write_atomic`]), noted in the folder's files log.
pub fn write_file(dir: &Path, name: &str, contents: &[u8]) -> Result<PathBuf> {
    let path = dir.join(name);
    write_atomic(&path, contents).with_context(|| format!("{}: cannot write", path.display()))?;
    record(&path);
    Ok(path)
}

/// Write `path` atomically from a streaming writer (see [`write_atomic_with`]),
/// noted in the files log of the folder that holds it.
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<()> {
    write_atomic_with(path, fill).with_context(|| format!("{}: cannot write", path.display()))?;
    record(path);
    Ok(())
}

/// Copy a file glance wrote, atomically, noted in the files log.
pub fn copy_file(from: &Path, to: &Path) -> Result<()> {
    let mut src =
        std::fs::File::open(from).with_context(|| format!("{}: cannot read", from.display()))?;
    write_with(to, |w| std::io::copy(&mut src, w).map(|_| ()))
        .with_context(|| format!("{}: cannot copy", from.display()))
}

/// The data rows of a CSV file of ours, split into fields, after checking its
/// header. Read streaming: no file glance wrote is refused for its size.
pub fn csv_rows(path: &Path, header_start: &str) -> Result<Vec<Vec<String>>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = std::io::BufReader::new(file).lines();
    let header = lines
        .next()
        .transpose()
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if !header.is_some_and(|h| h.starts_with(header_start)) {
        bail!(
            "{}: not a file glance wrote (its header does not start with {header_start:?})",
            path.display()
        );
    }
    let mut rows = Vec::new();
    for line in lines {
        let line = line.with_context(|| format!("{}: cannot read", path.display()))?;
        rows.push(line.split(',').map(str::to_string).collect());
    }
    Ok(rows)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn claim(maker: &str, force: bool) -> Claim {
        Claim {
            maker: maker.into(),
            command: format!("glance {maker}"),
            force,
            record: "config.toml".into(),
            record_text: "seed = 1\n".into(),
            inputs: vec![],
        }
    }

    #[test]
    fn a_second_claim_is_refused_naming_the_holder_and_released_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let held = lock(dir.path(), "glance train --out x").unwrap();
        let err = lock(dir.path(), "glance train").unwrap_err().to_string();
        assert!(err.contains("in use by `glance train --out x`"), "{err}");
        assert!(err.contains(&std::process::id().to_string()), "{err}");
        drop(held);
        assert!(!dir.path().join(META_DIR).join(LOCK_FILE).exists());
        lock(dir.path(), "again").unwrap();
    }

    #[test]
    fn a_stale_lock_of_this_host_is_taken_over_and_another_hosts_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let meta = dir.path().join(META_DIR);
        std::fs::create_dir_all(&meta).unwrap();
        // A PID that cannot be alive (above the kernel's pid_max).
        let dead = Holder {
            host: host_name(),
            pid: 0x3fff_fff0,
            command: "glance train".into(),
        };
        std::fs::write(meta.join(LOCK_FILE), dead.text()).unwrap();
        let l = lock(dir.path(), "new").unwrap();
        assert!(
            std::fs::read_to_string(meta.join(LOCK_FILE))
                .unwrap()
                .contains("command=new")
        );
        drop(l);
        std::fs::create_dir_all(&meta).unwrap();
        let other = Holder {
            host: "elsewhere.example".into(),
            pid: 1,
            command: "glance sweep".into(),
        };
        std::fs::write(meta.join(LOCK_FILE), other.text()).unwrap();
        let err = lock(dir.path(), "new").unwrap_err().to_string();
        assert!(
            err.contains("host elsewhere.example") && err.contains("rm "),
            "{err}"
        );
        assert!(
            meta.join(LOCK_FILE).exists(),
            "another host's lock is never broken"
        );
    }

    #[test]
    fn force_removes_what_glance_wrote_and_refuses_foreign_files() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        {
            let f = RunFolder::make(&out, &claim("train", false)).unwrap();
            std::fs::create_dir_all(out.join("a")).unwrap();
            write_file(&out.join("a"), "metrics.csv", b"x").unwrap();
            drop(f);
        }
        let err = RunFolder::make(&out, &claim("train", false))
            .unwrap_err()
            .to_string();
        assert!(err.contains("already holds results"), "{err}");
        let err = RunFolder::make(&out, &claim("sweep", false))
            .unwrap_err()
            .to_string();
        assert!(err.contains("was made by `glance train`"), "{err}");
        {
            let _f = RunFolder::make(&out, &claim("sweep", true)).unwrap();
            assert!(!out.join("a").exists(), "the old run's files are gone");
            assert!(out.join("config.toml").exists());
        }
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let err = RunFolder::make(&out, &claim("sweep", true))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("glance did not write (such as notes.txt)"),
            "{err}"
        );
        assert!(out.join("notes.txt").exists() && out.join("config.toml").exists());
        let foreign = dir.path().join("mine");
        std::fs::create_dir_all(&foreign).unwrap();
        std::fs::write(foreign.join("photo.jpg"), "x").unwrap();
        let err = RunFolder::make(&foreign, &claim("train", true))
            .unwrap_err()
            .to_string();
        assert!(err.contains("did not record"), "{err}");
    }

    #[test]
    fn resume_refuses_a_changed_input_naming_it_and_both_hashes() {
        let dir = tempfile::tempdir().unwrap();
        let map = dir.path().join("m.toml");
        std::fs::write(&map, "old").unwrap();
        let out = dir.path().join("run");
        let mut c = claim("train", false);
        c.inputs = vec![input("map", &map).unwrap()];
        drop(RunFolder::make(&out, &c).unwrap());
        drop(RunFolder::resume(&out, "train", "glance train --resume").unwrap());
        std::fs::write(&map, "new").unwrap();
        let err = RunFolder::resume(&out, "train", "r")
            .unwrap_err()
            .to_string();
        assert!(err.contains("m.toml: the map file changed"), "{err}");
        assert!(
            err.contains(&sha256(b"old")) && err.contains(&sha256(b"new")),
            "{err}"
        );
        std::fs::write(&map, "old").unwrap();
        std::fs::write(out.join("config.toml"), "seed = 2\n").unwrap();
        let err = RunFolder::resume(&out, "train", "r")
            .unwrap_err()
            .to_string();
        assert!(err.contains("the configuration changed"), "{err}");
        let err = RunFolder::resume(&out, "sweep", "r")
            .unwrap_err()
            .to_string();
        assert!(err.contains("was made by `glance train`"), "{err}");
    }

    #[test]
    fn an_output_onto_an_input_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let cat = dir.path().join("cat.jpg");
        std::fs::write(&cat, "x").unwrap();
        let err = refuse_output_onto_input("--overlay", &cat, &[&cat]).unwrap_err();
        assert!(err.to_string().contains("--overlay"), "{err}");
        let other = dir.path().join(".").join("cat.jpg");
        assert!(refuse_output_onto_input("--out", &other, &[&cat]).is_err());
        assert!(refuse_output_onto_input("--out", &dir.path().join("o.png"), &[&cat]).is_ok());
    }

    #[test]
    fn csv_rows_reads_files_larger_than_the_text_limit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        let row = "1,2,3\n";
        let n = (glance_core::io::MAX_TEXT_BYTES as usize / row.len()) + 10;
        let mut text = String::from("episode,avg_reward\n");
        text.push_str(&row.repeat(n));
        std::fs::write(&path, text).unwrap();
        assert_eq!(csv_rows(&path, "episode,avg_reward").unwrap().len(), n);
    }
}
