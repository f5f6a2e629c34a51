//! The visual loop's speed (issue 3): saliency + GIST of a 640 × 480 image,
//! and one whole visual-loop step on the default 96 × 64 field of view.
//!
//! Run: `cargo bench -p glance-core --bench vision`.

use std::sync::{Arc, OnceLock};

use divan::counter::ItemsCount;
use glance_core::action::PaperActions;
use glance_core::config::Config;
use glance_core::env::{Env, Mode, run_episode};
use glance_core::perception::visual::{Classifiers, Visual, VisualParams};
use glance_core::setup::{STREAM_AGENT, STREAM_WORLD, Setup, stream};
use glance_learn::Learner;
use glance_vision::render::{Content, Lamp, RenderParams, Scene, Tile, random_scene, render_into};
use glance_vision::saliency::{Bias, Params, analyse};
use glance_vision::{Image, gist};

fn main() {
    divan::main();
}

/// A 640 × 480 street-like test image: the FOV renderer's tiles at 213 × 240 px.
fn photo() -> Image {
    let scene = Scene {
        tiles: [
            Tile {
                content: Content::Building,
                style: 1,
            },
            Tile {
                content: Content::Road,
                style: 2,
            },
            Tile {
                content: Content::LightFront(Lamp::Red),
                style: 3,
            },
            Tile {
                content: Content::Billboard(Lamp::Green),
                style: 4,
            },
            Tile {
                content: Content::Road,
                style: 5,
            },
            Tile {
                content: Content::Car,
                style: 6,
            },
        ],
    };
    let p = RenderParams {
        tile: 240,
        ..RenderParams::default()
    };
    let mut big = Image::new(720, 480).unwrap();
    render_into(&scene, &p, 1, &mut big);
    let mut img = Image::new(640, 480).unwrap();
    for y in 0..480 {
        for x in 0..640 {
            let v = big.get(x, y);
            img.put(x as i64, y as i64, v);
        }
    }
    img
}

#[divan::bench(sample_count = 50)]
fn saliency_and_gist_640x480(bencher: divan::Bencher) {
    let img = photo();
    let params = Params::default();
    bencher.bench_local(|| {
        let a = analyse(&img, &params).unwrap();
        let s = a.saliency(&Bias::default());
        let g = gist::gist(&a);
        (s.map.data[0], g[0])
    });
}

#[divan::bench(sample_count = 50)]
fn saliency_and_gist_96x64(bencher: divan::Bencher) {
    let scene = random_scene(3, 0.5, 0.5);
    let mut img = Image::new(96, 64).unwrap();
    render_into(&scene, &RenderParams::default(), 1, &mut img);
    let params = Params::default();
    bencher.bench_local(|| {
        let a = analyse(&img, &params).unwrap();
        (a.saliency(&Bias::default()).map.data[0], gist::gist(&a)[0])
    });
}

fn classifiers() -> Arc<Classifiers> {
    static C: OnceLock<Arc<Classifiers>> = OnceLock::new();
    C.get_or_init(|| Arc::new(Classifiers::train(&VisualParams::default(), 1).unwrap()))
        .clone()
}

/// Whole visual-loop steps on map c: render, saliency with the attention's
/// prior, AOI, recognition, GIST, state, ε-greedy choice, world, critic, Q update.
#[divan::bench(sample_count = 10)]
fn visual_loop_step_96x64(bencher: divan::Bencher) {
    let setup = Setup::new(Config {
        eval_episodes: 0,
        ..Config::default()
    })
    .unwrap();
    let c = classifiers();
    let episodes = 20;
    bencher
        .counter(ItemsCount::new((episodes * 100) as u64))
        .bench_local(|| {
            let vp = VisualParams::default();
            let perception = Visual::new(vp, c.clone(), 1).unwrap();
            let mut env = Env::new(
                &setup.world,
                perception,
                PaperActions,
                &setup.critic,
                stream(1, STREAM_WORLD),
            );
            let mut learner = setup.learner().unwrap();
            let mut rng = stream(1, STREAM_AGENT);
            for ep in 0..episodes {
                learner.begin_episode(ep, 2000);
                run_episode(&mut env, &mut learner, Mode::Learn, 100, &mut rng, &mut ());
            }
        });
}
