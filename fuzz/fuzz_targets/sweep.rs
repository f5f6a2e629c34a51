//! Fuzz the sweep file reader and the run folders' names: `cargo fuzz run sweep --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::sweep(data));
