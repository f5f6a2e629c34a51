//! Fuzz the map reader: `cargo fuzz run map --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::map(data));
