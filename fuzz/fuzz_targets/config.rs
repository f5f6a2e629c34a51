//! Fuzz the config reader: `cargo fuzz run config --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::config(data));
