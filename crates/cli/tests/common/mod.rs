//! Helpers shared by the integration tests: running the binary, paths, folder contents.
// Each test crate uses a different subset.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Run the `glance` binary.
pub fn glance(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_glance"))
        .args(args)
        .output()
        .unwrap()
}

/// Run it, expecting success; its standard output.
pub fn ok(args: &[&str]) -> String {
    let out = glance(args);
    assert!(
        out.status.success(),
        "glance {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Run it, expecting failure; its standard error.
pub fn fails(args: &[&str]) -> String {
    let out = glance(args);
    assert!(!out.status.success(), "glance {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A path of the repository.
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file below `dir`, by relative path, with its bytes, sorted; the
/// folder's own records (`.glance/`: lock, manifest naming the command line,
/// files log in the order written) left out.
pub fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.file_name().is_some_and(|n| n == ".glance") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

/// Write every file of a finished reproduction as `glance reproduce` does:
/// the lab's CSV files, each run's `rules.md` and curve, the report, the page.
pub fn write_reproduction(r: &glance_lab::reproduce::Reproduction) {
    let out = &r.options.out;
    r.write().unwrap();
    glance_report::run::render_runs(out).unwrap();
    glance_report::experiments::reproduce::write(r).unwrap();
    glance_report::html::write(out, None).unwrap();
}
