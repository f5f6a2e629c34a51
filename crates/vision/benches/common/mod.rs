//! The fixed 640 × 480 test image of the vision benchmarks (shared by
//! `benches/saliency.rs` and `examples/frames.rs`, so that the divan figure
//! and the callgrind count measure the same frame).

use glance_vision::Image;
use glance_vision::render::{Content, Lamp, RenderParams, Scene, Tile, render_into};

/// A 640 × 480 street-like image: the FOV renderer's tiles at 240 px, cropped
/// (the same image as `crates/core/benches/vision.rs`).
pub fn photo() -> Image {
    let tile = |content, style| Tile { content, style };
    let scene = Scene {
        tiles: [
            tile(Content::Building, 1),
            tile(Content::Road, 2),
            tile(Content::LightFront(Lamp::Red), 3),
            tile(Content::Billboard(Lamp::Green), 4),
            tile(Content::Road, 5),
            tile(Content::Car, 6),
        ],
    };
    let p = RenderParams {
        tile: 240,
        ..RenderParams::default()
    };
    let (Ok(mut big), Ok(mut img)) = (Image::new(720, 480), Image::new(640, 480)) else {
        unreachable!("fixed sizes are valid")
    };
    render_into(&scene, &p, 1, &mut big);
    for y in 0..480 {
        for x in 0..640 {
            img.put(x as i64, y as i64, big.get(x, y));
        }
    }
    img
}

/// The default 96 × 64 field of view of the visual loop, scene 3.
pub fn fov() -> Image {
    let scene = glance_vision::render::random_scene(3, 0.5, 0.5);
    let Ok(mut img) = Image::new(96, 64) else {
        unreachable!("fixed sizes are valid")
    };
    render_into(&scene, &RenderParams::default(), 1, &mut img);
    img
}
