//! The house's shape, checked: crates by job with arrows one way (the leaves
//! know nothing of the loop, the loop nothing of the lab, the lab nothing of
//! the reports, the Python extension nothing of the reports or the command
//! line), and no import circle between the modules of any crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// The platform cargo builds for here, from `cargo -vV`.
fn host() -> String {
    let out = Command::new(env!("CARGO"))
        .arg("-vV")
        .output()
        .expect("cargo -vV runs");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("cargo -vV names its host")
        .to_string()
}

fn metadata() -> Value {
    // Only this platform's dependencies: offline, the registry cache holds no
    // others (no Windows-only crate's manifest, for one).
    let out = Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--offline"])
        .args(["--filter-platform", &host()])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON")
}

/// Package name → the names of every package it depends on to build (normal
/// dependencies, transitively; no dev or build dependencies).
fn closures(meta: &Value) -> BTreeMap<String, BTreeSet<String>> {
    let name_of: BTreeMap<String, String> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["id"].as_str().unwrap().to_string(),
                p["name"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let mut direct: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().unwrap() {
        let id = node["id"].as_str().unwrap().to_string();
        let deps = node["deps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| {
                d["dep_kinds"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|k| k["kind"].is_null())
            })
            .map(|d| d["pkg"].as_str().unwrap().to_string())
            .collect();
        direct.insert(id, deps);
    }
    let mut out = BTreeMap::new();
    for id in direct.keys() {
        let mut seen = BTreeSet::new();
        let mut stack = vec![id.clone()];
        while let Some(x) = stack.pop() {
            for d in direct.get(&x).into_iter().flatten() {
                if seen.insert(d.clone()) {
                    stack.push(d.clone());
                }
            }
        }
        out.insert(
            name_of[id].clone(),
            seen.iter().map(|d| name_of[d].clone()).collect(),
        );
    }
    out
}

#[test]
fn crates_depend_one_way() {
    let deps = closures(&metadata());
    let of = |name: &str| {
        deps.get(name)
            .unwrap_or_else(|| panic!("no package {name}"))
    };
    let ours = [
        "glance-world",
        "glance-learn",
        "glance-vision",
        "glance-core",
        "glance-lab",
        "glance-report",
        "glance-cli",
        "glance-py",
    ];
    // Each crate may depend only on the crates before it in this order, and not on all of those.
    let allowed: [(&str, &[&str]); 8] = [
        ("glance-world", &[]),
        ("glance-learn", &[]),
        ("glance-vision", &[]),
        (
            "glance-core",
            &["glance-world", "glance-learn", "glance-vision"],
        ),
        (
            "glance-lab",
            &[
                "glance-world",
                "glance-learn",
                "glance-vision",
                "glance-core",
            ],
        ),
        (
            "glance-report",
            &[
                "glance-world",
                "glance-learn",
                "glance-vision",
                "glance-core",
                "glance-lab",
            ],
        ),
        (
            "glance-cli",
            &[
                "glance-world",
                "glance-learn",
                "glance-vision",
                "glance-core",
                "glance-lab",
                "glance-report",
            ],
        ),
        (
            "glance-py",
            &[
                "glance-world",
                "glance-learn",
                "glance-vision",
                "glance-core",
            ],
        ),
    ];
    for (krate, may) in allowed {
        for dep in of(krate).iter().filter(|d| ours.contains(&d.as_str())) {
            assert!(
                may.contains(&dep.as_str()),
                "{krate} depends on {dep}: arrows point one way (leaves ← core ← lab ← report ← cli; py on core and the leaves only)"
            );
        }
    }
    for heavy in ["clap", "plotters", "pulldown-cmark", "image", "anyhow"] {
        assert!(
            !of("glance-py").contains(heavy),
            "the Python extension depends on {heavy}: it must build from the core and the leaves only"
        );
    }
    for renderer in ["plotters", "pulldown-cmark", "clap"] {
        for krate in ["glance-core", "glance-lab"] {
            assert!(
                !of(krate).contains(renderer),
                "{krate} depends on {renderer}: it writes data, it does not render"
            );
        }
    }
}

/// The `.rs` files of a crate's `src/`, by module name (the file stem, or the folder of a `mod.rs`).
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
                let name = if stem == "mod" {
                    p.parent()
                        .unwrap()
                        .file_name()
                        .unwrap()
                        .to_string_lossy()
                        .into_owned()
                } else {
                    stem
                };
                if !["lib", "main"].contains(&name.as_str()) {
                    out.insert(name, p);
                }
            }
        }
    }
    out
}

#[test]
fn no_module_imports_itself_through_another() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for krate in [
        "world", "learn", "vision", "core", "lab", "report", "cli", "py",
    ] {
        let mods = modules(&root.join(krate).join("src"));
        let mut edges: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
        for (name, path) in &mods {
            let text = std::fs::read_to_string(path).unwrap();
            for other in mods.keys() {
                if other != name
                    && (text.contains(&format!("crate::{other}::"))
                        || text.contains(&format!("crate::{other};"))
                        || text.contains(&format!("crate::{other}}}"))
                        || text.contains(&format!("crate::{other},"))
                        || text.contains(&format!("crate::{{{other}")))
                {
                    edges.entry(name).or_default().insert(other);
                }
            }
        }
        // A depth-first search for a back edge.
        fn visit<'a>(
            m: &'a str,
            edges: &BTreeMap<&'a str, BTreeSet<&'a str>>,
            path: &mut Vec<&'a str>,
            done: &mut BTreeSet<&'a str>,
        ) -> Option<Vec<&'a str>> {
            if let Some(i) = path.iter().position(|p| *p == m) {
                let mut cycle = path[i..].to_vec();
                cycle.push(m);
                return Some(cycle);
            }
            if !done.insert(m) {
                return None;
            }
            path.push(m);
            for n in edges.get(m).into_iter().flatten() {
                if let Some(c) = visit(n, edges, path, done) {
                    return Some(c);
                }
            }
            path.pop();
            None
        }
        let mut done = BTreeSet::new();
        for m in mods.keys() {
            if let Some(cycle) = visit(m, &edges, &mut Vec::new(), &mut done) {
                panic!("crates/{krate}: an import circle: {}", cycle.join(" → "));
            }
        }
    }
}

#[test]
fn the_python_extension_builds_on_the_core_and_vision_only() {
    // Its own workspace dependencies, not what they pull in: the world and
    // the learner reach it through the core (`glance_core::world`).
    let meta = metadata();
    let py = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "glance-py")
        .expect("the package glance-py");
    let mut direct: Vec<&str> = py["dependencies"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["kind"].is_null() && d["path"].is_string())
        .map(|d| d["name"].as_str().unwrap())
        .collect();
    direct.sort();
    assert_eq!(
        direct,
        ["glance-core", "glance-vision"],
        "crates/py depends directly on {direct:?}: the extension builds on the core and vision only"
    );
}

#[test]
fn the_python_extensions_crates_include_only_their_own_files() {
    // The sdist (python/, maturin) holds the crates the extension builds
    // from, not the repository around them: a file those crates include at
    // compile time must lie inside the crate that includes it (maps/ and
    // rules/ are copied into crates/world and crates/core for that).
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for krate in ["world", "learn", "vision", "core", "py"] {
        let dir = root.join(krate).canonicalize().unwrap();
        let mut stack = vec![dir.join("src")];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                    continue;
                }
                if p.extension().is_none_or(|x| x != "rs") {
                    continue;
                }
                let text = std::fs::read_to_string(&p).unwrap();
                for mac in ["include_str!(\"", "include_bytes!(\""] {
                    for (i, _) in text.match_indices(mac) {
                        let rest = &text[i + mac.len()..];
                        let rel = &rest[..rest.find('"').unwrap()];
                        let target = p.parent().unwrap().join(rel);
                        let target = target
                            .canonicalize()
                            .unwrap_or_else(|e| panic!("{}: {rel}: {e}", p.display()));
                        assert!(
                            target.starts_with(&dir),
                            "{} includes {rel}, outside crates/{krate}: copy it into the crate (the sdist holds only the crates)",
                            p.display()
                        );
                    }
                }
            }
        }
    }
}
