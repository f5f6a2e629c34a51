//! Golden digests: behaviour that must not change, pinned by the SHA-256 of the
//! data files (CSV and JSON) that training runs, the paper's reproduction, every
//! experiment and a sweep write for fixed configurations and seeds.
//!
//! The digests live in `tests/golden/digests.txt`, one `case path sha256` line
//! per file. When an output changes on purpose, regenerate the file with
//! `GLANCE_GOLDEN_UPDATE=1 cargo test --test golden` and commit it on its own,
//! saying why in the commit message.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{files, ok, s};
use sha2::{Digest, Sha256};

/// One pinned command: a name, and its arguments with `OUT` for the output folder.
struct Case {
    name: String,
    args: Vec<String>,
}

fn case(name: &str, args: &str) -> Case {
    Case {
        name: name.into(),
        args: args.split_whitespace().map(String::from).collect(),
    }
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for map in ["c", "d"] {
        for critic in ["rules", "traffic"] {
            for learner in ["q-learning", "double-q"] {
                out.push(case(
                    &format!("train-{map}-{critic}-{learner}"),
                    &format!(
                        "train --map {map} --critic {critic} --set learner={learner} --episodes 300 --seed 3 --out OUT -q"
                    ),
                ));
            }
        }
    }
    for (name, set) in [
        ("sarsa", "learner=sarsa"),
        ("expected-sarsa", "learner=expected-sarsa"),
        ("q-lambda", "learner=q-lambda"),
        ("softmax", "policy=softmax"),
        ("attention-random", "attention=random"),
        ("attention-FR", "attention=FR"),
        ("q-init", "q_init=5"),
    ] {
        out.push(case(
            &format!("train-c-traffic-{name}"),
            &format!(
                "train --map c --critic traffic --set {set} --episodes 300 --seed 5 --out OUT -q"
            ),
        ));
    }
    // Map e: cars, pedestrians and the road-user state (symbolic k = 1 under
    // both critics, a set of two cells, and the visual world from pixels).
    for critic in ["rules", "traffic"] {
        out.push(case(
            &format!("train-e-{critic}"),
            &format!("train --map e --critic {critic} --episodes 300 --seed 3 --out OUT -q"),
        ));
    }
    out.push(case(
        "train-e-traffic-k2",
        "train --map e --critic traffic --set attention_cells=2 --episodes 300 --seed 3 --out OUT -q",
    ));
    out.push(case(
        "train-e-visual",
        "train --world visual --map e --critic traffic --episodes 20 --steps 30 --set train_images=200 --out OUT -q",
    ));
    out.push(case(
        "road-users",
        "experiment road-users --seeds 2 --episodes 200 --ks 1,2 --out OUT -q",
    ));
    for world in ["visual", "visual-bottom-up"] {
        out.push(case(
            &format!("train-{world}"),
            &format!("train --world {world} --map a --episodes 20 --steps 30 --out OUT -q"),
        ));
    }
    out.push(case(
        "reproduce",
        "reproduce --seeds 2 --episodes 300 --out OUT -q",
    ));
    out.push(case(
        "learners",
        "experiment learners --seeds 2 --episodes 300 --out OUT -q",
    ));
    out.push(case(
        "transfer",
        "experiment transfer --seeds 2 --episodes 200 --out OUT -q",
    ));
    out.push(case(
        "bottleneck",
        "experiment bottleneck --seeds 2 --episodes 200 --ks 0,1,2 --sweep-k 1 --attention-rewards 0,-0.1 --out OUT -q",
    ));
    out
}

/// `case path` → SHA-256 of every CSV and JSON file a case wrote.
fn digest_dir(name: &str, dir: &Path, into: &mut BTreeMap<String, String>) {
    for (path, bytes) in files(dir) {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext != "csv" && ext != "json" {
            continue;
        }
        let hash = Sha256::digest(&bytes);
        let hex: String = hash.iter().map(|b| format!("{b:02x}")).collect();
        let rel = path.to_string_lossy().replace('\\', "/");
        into.insert(format!("{name} {rel}"), hex);
    }
}

#[test]
fn outputs_match_their_golden_digests() {
    let dir = tempfile::tempdir().unwrap();
    let mut got = BTreeMap::new();
    for c in cases() {
        let out = dir.path().join(&c.name);
        let args: Vec<String> = c
            .args
            .iter()
            .map(|a| {
                if a == "OUT" {
                    s(&out).to_string()
                } else {
                    a.clone()
                }
            })
            .collect();
        ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
        digest_dir(&c.name, &out, &mut got);
    }
    let sweep = dir.path().join("grid.toml");
    std::fs::write(
        &sweep,
        "seeds = 2\n[base]\nepisodes = 50\neval_episodes = 5\n[grid]\nalpha = [0.1, 0.5]\ncritic = [\"rules\", \"traffic\"]\n",
    )
    .unwrap();
    let out = dir.path().join("sweep");
    ok(&["sweep", s(&sweep), "--out", s(&out), "-q"]);
    digest_dir("sweep", &out, &mut got);

    let text: String = got.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/digests.txt");
    if std::env::var_os("GLANCE_GOLDEN_UPDATE").is_some() {
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(&file, &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&file).unwrap_or_default();
    let want: BTreeMap<&str, &str> = want.lines().filter_map(|l| l.rsplit_once(' ')).collect();
    let mut problems = Vec::new();
    for (k, v) in &got {
        match want.get(k.as_str()) {
            None => problems.push(format!("new file, not pinned: {k}")),
            Some(w) if w != v => problems.push(format!("changed: {k}")),
            Some(_) => {}
        }
    }
    for k in want.keys() {
        if !got.contains_key(*k) {
            problems.push(format!("no longer written: {k}"));
        }
    }
    assert!(
        problems.is_empty(),
        "{} golden digest(s) differ (if on purpose, GLANCE_GOLDEN_UPDATE=1 and commit on its own):\n{}",
        problems.len(),
        problems.join("\n")
    );
}
