//! The four paper maps of Fig. 3 (`a`–`d`) and the city with traffic of issue
//! #15 (`e`), built into the binary from this crate's own `maps/` folder, so
//! that the crate builds from its own files (the Python sdist holds only the
//! crates). The same files live under the repository's `maps/` for people to
//! copy; `tests/builtin_copies.rs` holds the two folders equal.

use crate::map::{Map, MapErrors};

/// (name, file text) of every built-in map.
pub const BUILTIN: [(&str, &str); 5] = [
    ("a", include_str!("../maps/a.toml")),
    ("b", include_str!("../maps/b.toml")),
    ("c", include_str!("../maps/c.toml")),
    ("d", include_str!("../maps/d.toml")),
    ("e", include_str!("../maps/e.toml")),
];

/// The names of the built-in maps.
pub fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTIN.iter().map(|(n, _)| *n)
}

/// A built-in map by name, or `None` for an unknown name.
pub fn builtin(name: &str) -> Option<Result<Map, MapErrors>> {
    BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(n, src)| Map::parse(&format!("<built-in map {n}>"), src))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_map_is_valid() {
        for name in builtin_names() {
            if let Err(e) = builtin(name).unwrap() {
                panic!("{e}");
            }
        }
    }
}
