//! Fuzz the rules reader: `cargo fuzz run rules --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::rules(data));
