//! Fuzz the qtable reader: `cargo fuzz run qtable --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::qtable(data));
