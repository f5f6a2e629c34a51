//! Fuzz the checkpoint reader: `cargo fuzz run checkpoint --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::checkpoint(data));
