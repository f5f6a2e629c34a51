//! Fuzz the run folder's records (manifest and lock): `cargo fuzz run folder --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::folder(data));
