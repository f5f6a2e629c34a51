//! The early visual stage's speed: saliency + GIST of one frame, at 640 × 480
//! and at the visual loop's 96 × 64, on one core; fresh analyses and
//! re-analyses into kept buffers (what the visual loop does each step).
//!
//! Run: `cargo bench -p glance-vision --bench saliency`. Instruction counts of
//! the same frames: `examples/frames.rs`.

mod common;

use glance_vision::saliency::{Bias, Params, analyse};
use glance_vision::{Image, gist};

fn main() {
    divan::main();
}

fn fresh(img: &Image) -> (f32, f32) {
    let a = analyse(img, &Params::default()).unwrap();
    (a.saliency(&Bias::default()).map.data[0], gist::gist(&a)[0])
}

#[divan::bench(sample_count = 100)]
fn saliency_and_gist_640x480(bencher: divan::Bencher) {
    let img = common::photo();
    bencher.bench_local(|| fresh(&img));
}

#[divan::bench(sample_count = 100)]
fn saliency_and_gist_640x480_reanalysed(bencher: divan::Bencher) {
    let img = common::photo();
    let mut a = analyse(&img, &Params::default()).unwrap();
    bencher.bench_local(|| {
        a.reanalyse(&img).unwrap();
        (a.saliency(&Bias::default()).map.data[0], gist::gist(&a)[0])
    });
}

#[divan::bench(sample_count = 100)]
fn saliency_and_gist_96x64(bencher: divan::Bencher) {
    let img = common::fov();
    bencher.bench_local(|| fresh(&img));
}
