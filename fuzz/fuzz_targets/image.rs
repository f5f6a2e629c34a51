//! Fuzz the image reader and the saliency model: `cargo fuzz run image --sanitizer none` (from the repository root).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| glance::harness::image(data));
