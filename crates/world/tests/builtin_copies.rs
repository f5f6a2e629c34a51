//! The built-in maps are compiled from this crate's `maps/` (so that the crate,
//! and the Python sdist made of the crates, builds from its own files); the
//! repository's `maps/` holds the same files for people to read and copy. The
//! two folders must hold the same files, byte for byte, and every file must be
//! a built-in map.

use std::collections::BTreeMap;
use std::path::Path;

fn tomls(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect()
}

#[test]
fn the_crates_maps_are_the_repositorys_maps() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ours = tomls(&here.join("maps"));
    let repo = tomls(&here.join("../../maps"));
    assert_eq!(
        ours.keys().collect::<Vec<_>>(),
        repo.keys().collect::<Vec<_>>(),
        "crates/world/maps and maps/ hold different files: copy maps/*.toml into crates/world/maps"
    );
    for (name, bytes) in &repo {
        assert!(
            &ours[name] == bytes,
            "crates/world/maps/{name} differs from maps/{name}: copy it over (cp maps/*.toml crates/world/maps/)"
        );
    }
    let builtin: Vec<String> = glance_world::builtin_names()
        .map(|n| format!("{n}.toml"))
        .collect();
    assert_eq!(
        builtin,
        repo.keys().cloned().collect::<Vec<_>>(),
        "every file of maps/ is a built-in map (crates/world/src/builtin.rs)"
    );
    for (name, src) in glance_world::BUILTIN {
        assert_eq!(
            src.as_bytes(),
            &repo[&format!("{name}.toml")][..],
            "built-in map {name}"
        );
    }
}
