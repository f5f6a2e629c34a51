//! The documentation tells the truth about the command (issue 13).
//!
//! 1. Every command shown in `README.md` and `docs/*.md` runs: page by page, in
//!    page order, every line of a ```` ```sh ```` block that starts with
//!    `glance ` (or makes a file it needs: `cp`, `mkdir`, `printf`; see
//!    [`runnable`]) and every inline code span that starts with `glance `, each page in a fresh copy of the
//!    repository (the files git tracks, where a user who cloned it stands) with
//!    the built `glance` first on `PATH` (the fuzz corpora left out). A synopsis with placeholders goes in a
//!    ```` ```text ```` block; a block, paragraph or table that must not run has
//!    `<!-- no-run -->` on the line before it.
//! 2. The generated references (`docs/cli-reference.md`,
//!    `docs/config-reference.md`, `docs/glance.1`) are what the code generates;
//!    `GLANCE_BLESS=1` rewrites them.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use common::{ok, repo};

/// A command found on a page: the line it starts on and its text.
#[derive(Debug, PartialEq)]
struct Shown {
    line: usize,
    command: String,
}

const NO_RUN: &str = "<!-- no-run -->";

/// What the runner runs of a ```` ```sh ```` block's lines: `glance` commands,
/// and the few commands that make the files they read (`cp`, `mkdir`,
/// `printf`). Installs, builds, `python`, `pip` and cluster scripts never run,
/// marked or not: the test must not change the machine it runs on.
fn runnable(line: &str) -> bool {
    ["glance ", "cp ", "mkdir ", "printf "]
        .iter()
        .any(|p| line.starts_with(p))
}

/// The commands of one Markdown page, in page order.
fn shown_commands(text: &str) -> Vec<Shown> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut skip_next = false;
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i].trim_start();
        if line.trim() == NO_RUN {
            skip_next = true;
            i += 1;
            continue;
        }
        if let Some(info) = line.strip_prefix("```") {
            let runs = info.trim() == "sh" && !skip_next;
            skip_next = false;
            i += 1;
            let mut pending: Option<(usize, String)> = None;
            while i < lines.len() && !lines[i].trim_start().starts_with("```") {
                if runs {
                    let l = lines[i].trim();
                    let (start, mut text) = pending.take().unwrap_or((i + 1, String::new()));
                    if let Some(cont) = l.strip_suffix('\\') {
                        text.push_str(cont.trim_end());
                        text.push(' ');
                        pending = Some((start, text));
                    } else {
                        text.push_str(l);
                        let t = text.trim();
                        if runnable(t) {
                            out.push(Shown {
                                line: start,
                                command: t.to_string(),
                            });
                        }
                    }
                }
                i += 1;
            }
            i += 1; // the closing fence
            continue;
        }
        if line.trim().is_empty() {
            i += 1;
            continue;
        }
        // A paragraph (or a table, a list): up to the next blank line or fence.
        let start = i;
        let mut para = Vec::new();
        while i < lines.len()
            && !lines[i].trim().is_empty()
            && !lines[i].trim_start().starts_with("```")
            && lines[i].trim() != NO_RUN
        {
            para.push(lines[i]);
            i += 1;
        }
        if std::mem::take(&mut skip_next) {
            continue;
        }
        let para = para.join("\n");
        for span in inline_spans(&para) {
            let span = span.replace('\n', " ");
            let span = span.trim();
            if let Some(rest) = span.strip_prefix("glance ")
                && !rest.trim().is_empty()
            {
                out.push(Shown {
                    line: start + 1,
                    command: span.to_string(),
                });
            }
        }
    }
    out
}

/// The single-backtick code spans of a paragraph (spans in longer backtick
/// runs, such as ```` ```sh ```` written in prose, are not commands).
fn inline_spans(para: &str) -> Vec<String> {
    let b = para.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'`' {
            i += 1;
            continue;
        }
        let run = b[i..].iter().take_while(|&&c| c == b'`').count();
        let open = i + run;
        // The closing run of the same length.
        let mut j = open;
        let mut close = None;
        while j < b.len() {
            if b[j] == b'`' {
                let r = b[j..].iter().take_while(|&&c| c == b'`').count();
                if r == run {
                    close = Some(j);
                    break;
                }
                j += r;
            } else {
                j += 1;
            }
        }
        match close {
            Some(c) => {
                if run == 1 {
                    spans.push(para[open..c].to_string());
                }
                i = c + run;
            }
            None => i = open,
        }
    }
    spans
}

/// `README.md`, then every `docs/*.md` by name.
fn pages() -> Vec<PathBuf> {
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    let mut pages = vec![repo("README.md")];
    pages.extend(docs);
    pages
}

/// A fresh copy of the repository's tracked files in `dest`.
fn copy_repository(dest: &Path) {
    let root = repo("");
    let listed = Command::new("git")
        .arg("-C")
        .arg(&root)
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .output()
        .expect("git must be installed to copy the repository");
    assert!(listed.status.success(), "git ls-files failed");
    for name in listed.stdout.split(|&c| c == 0).filter(|n| !n.is_empty()) {
        let name = std::str::from_utf8(name).unwrap();
        let from = root.join(name);
        // The fuzz corpora (thousands of files) are not where a user stands.
        if !from.is_file()
            || name.starts_with("fuzz/corpus/")
            || name.starts_with("fuzz/regressions/")
        {
            continue; // deleted in the work tree
        }
        let to = dest.join(name);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(&from, &to).unwrap();
    }
}

/// A folder holding only `glance`, to put first on `PATH`.
fn bin_dir(tmp: &Path) -> PathBuf {
    let bin = tmp.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = Path::new(env!("CARGO_BIN_EXE_glance"));
    #[cfg(unix)]
    std::os::unix::fs::symlink(exe, bin.join("glance")).unwrap();
    #[cfg(not(unix))]
    std::fs::copy(exe, bin.join("glance.exe")).unwrap();
    bin
}

#[test]
fn every_command_shown_in_the_readme_and_the_docs_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let bin = bin_dir(tmp.path());
    let path = std::env::join_paths(
        std::iter::once(bin).chain(std::env::split_paths(&std::env::var_os("PATH").unwrap())),
    )
    .unwrap();
    let started = Instant::now();
    let mut ran = 0;
    let mut failed = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        let commands = shown_commands(&text);
        if commands.is_empty() {
            continue;
        }
        let name = page
            .strip_prefix(repo(""))
            .unwrap_or(&page)
            .display()
            .to_string();
        let here = tmp.path().join(format!("page-{ran}"));
        copy_repository(&here);
        let page_started = Instant::now();
        for shown in &commands {
            let t = Instant::now();
            let out = Command::new("bash")
                .args(["-e", "-o", "pipefail", "-c", &shown.command])
                .current_dir(&here)
                .env("PATH", &path)
                .env("NO_COLOR", "1")
                .output()
                .unwrap();
            if !out.status.success() {
                let err = String::from_utf8_lossy(&out.stderr);
                let tail: Vec<&str> = err.lines().rev().take(8).collect();
                failed.push(format!(
                    "{name}:{}: `{}` failed ({}):\n{}",
                    shown.line,
                    shown.command,
                    out.status,
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                ));
            }
            eprintln!(
                "{name}:{}: {:.1} s  {}",
                shown.line,
                t.elapsed().as_secs_f64(),
                shown.command
            );
            ran += 1;
        }
        eprintln!(
            "{name}: {} commands in {:.1} s",
            commands.len(),
            page_started.elapsed().as_secs_f64()
        );
        std::fs::remove_dir_all(&here).unwrap();
    }
    eprintln!("{ran} commands in {:.1} s", started.elapsed().as_secs_f64());
    assert!(
        failed.is_empty(),
        "{} of {ran} commands failed:\n\n{}",
        failed.len(),
        failed.join("\n\n")
    );
    assert!(ran > 40, "only {ran} commands found in the README and docs");
}

#[test]
fn the_command_finder_reads_blocks_spans_and_markers() {
    let page = "\
Run `glance maps` and `glance map show c`, not `glance` alone nor `map show`.

```sh
glance train \\
  --episodes 5
# a comment
cp a b
pip install ./python
cargo build --release
```

```text
glance train [--out DIR]
```

<!-- no-run -->
```sh
glance reproduce --visual
```

<!-- no-run -->
| a | `glance reproduce --visual` |

Written in prose: ```` ```sh ```` and `glance rules
glance-runs/x` across a line.
";
    let found: Vec<String> = shown_commands(page)
        .into_iter()
        .map(|s| s.command)
        .collect();
    assert_eq!(
        found,
        [
            "glance maps",
            "glance map show c",
            "glance train --episodes 5",
            "cp a b",
            "glance rules glance-runs/x",
        ]
    );
}

/// Compare a checked-in page with what the code generates, or rewrite it.
fn check_generated(path: &str, generated: &str) {
    let file = repo(path);
    if std::env::var_os("GLANCE_BLESS").is_some() {
        std::fs::write(&file, generated).unwrap();
        return;
    }
    let checked_in = std::fs::read_to_string(&file).unwrap_or_default();
    assert!(
        checked_in == generated,
        "{path} differs from what the code generates; run `GLANCE_BLESS=1 cargo test -p glance-cli --test docs generated` and commit it"
    );
}

#[test]
fn generated_references_match_the_code() {
    check_generated("docs/cli-reference.md", &ok(&["docs", "cli-reference"]));
    check_generated("docs/config-reference.md", &ok(&["config", "--markdown"]));
    check_generated("docs/glance.1", &ok(&["docs", "man"]));
}

#[test]
fn the_references_name_every_command_and_key() {
    let cli = ok(&["docs", "cli-reference"]);
    for name in [
        "## glance reproduce",
        "## glance train",
        "## glance experiment learners",
        "## glance experiment bottleneck",
        "## glance map check",
        "## glance completions",
    ] {
        assert!(cli.contains(name), "{name} missing from the CLI reference");
    }
    assert!(
        !cli.contains("## glance docs"),
        "the hidden command is listed"
    );
    let config = ok(&["config", "--markdown"]);
    let defaults: toml::Table = toml::from_str(&ok(&["config"])).unwrap();
    for key in defaults.keys() {
        assert!(
            config.contains(&format!("| `{key}` |")),
            "{key} missing from the configuration reference"
        );
    }
    assert!(config.contains("| `light_flip_p` | `unset` |"), "{config}");
}

#[test]
fn completions_are_scripts_for_each_shell() {
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef glance"),
        ("fish", "complete -c glance"),
    ] {
        let script = ok(&["completions", shell]);
        assert!(script.contains(marker), "{shell}: {script}");
        assert!(
            script.contains("reproduce"),
            "{shell} completes no subcommand"
        );
    }
}
