//! Saliency + GIST of the benchmark frames, `N` times each, for instruction
//! counts that do not depend on the machine's load:
//!
//! ```text
//! cargo build --release -p glance-vision --example frames
//! valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.1 target/release/examples/frames 640x480 1
//! valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.11 target/release/examples/frames 640x480 11
//! ```
//!
//! The difference of the two totals over 10 is one frame's count, free of the
//! start-up and the image's rendering. Frames: `640x480` (the fixed street
//! image of `benches/saliency.rs`) or `96x64` (the visual loop's field of
//! view); a third argument `reanalyse` analyses into the kept buffers of one
//! analysis, as the visual loop does, instead of a fresh analysis per frame.

#[path = "../benches/common/mod.rs"]
mod common;

use glance_vision::gist;
use glance_vision::saliency::{Bias, Params, analyse};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let img = match args.get(1).map(String::as_str) {
        Some("96x64") => common::fov(),
        _ => common::photo(),
    };
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let reuse = args.get(3).is_some_and(|s| s == "reanalyse");
    let mut acc = 0.0f32;
    let mut kept = analyse(&img, &Params::default()).expect("a valid frame");
    for _ in 0..n {
        let fresh;
        let a = if reuse {
            kept.reanalyse(&img).expect("a valid frame");
            &kept
        } else {
            fresh = analyse(&img, &Params::default()).expect("a valid frame");
            &fresh
        };
        acc += a.saliency(&Bias::default()).map.data[0] + gist::gist(a)[0];
    }
    println!("{acc}");
}
