//! Replays every saved fuzz input (the corpora under `fuzz/corpus/` and the
//! crash regressions under `fuzz/regressions/`) through the readers: none may panic.

use std::path::Path;

use glance_lab::harness::TARGETS;

#[test]
fn every_saved_fuzz_input_is_handled_without_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    for (name, target) in TARGETS {
        let mut count = 0;
        for dir in ["corpus", "regressions"] {
            let Ok(entries) = std::fs::read_dir(root.join(dir).join(name)) else {
                continue;
            };
            for entry in entries {
                let path = entry.unwrap().path();
                target(&std::fs::read(&path).unwrap());
                count += 1;
            }
        }
        assert!(count > 0, "no saved inputs for fuzz target {name}");
    }
}
