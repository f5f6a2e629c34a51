//! The saliency model's validation: degenerate images, a golden digest, and
//! the top-down bias (issue 3; search displays are in `search.rs`).

use glance_vision::render::{Content, Lamp, RenderParams, Scene, Tile, render, tile_rect};
use glance_vision::saliency::{Bias, Normalization, Params, Scales, analyse};
use glance_vision::{Image, VisionError, gist, recognise};

#[test]
fn a_uniform_image_gives_a_flat_map_without_nan() {
    let mut img = Image::new(160, 120).unwrap();
    img.fill_rect(0, 0, 160, 120, [0.3, 0.6, 0.2]);
    for how in [
        Normalization::MaxLocal,
        Normalization::Iterative { iterations: 5 },
    ] {
        let params = Params {
            normalization: how,
            ..Params::default()
        };
        let a = analyse(&img, &params).unwrap();
        let s = a.saliency(&Bias::default());
        assert!(s.map.data.iter().all(|v| *v == 0.0), "{how:?}");
        assert!(gist::gist(&a).iter().all(|v| v.is_finite()));
        assert!(s.fixations(3).is_empty());
    }
}

#[test]
fn tiny_huge_and_grey_images_give_a_result_or_an_error() {
    let one = Image::new(1, 1).unwrap();
    assert!(matches!(
        analyse(&one, &Params::default()),
        Err(VisionError::TooSmall { .. })
    ));
    assert!(matches!(
        Image::new(100_000, 100_000),
        Err(VisionError::TooLarge { .. })
    ));
    assert!(matches!(Image::new(0, 5), Err(VisionError::Empty { .. })));
    // The smallest accepted image works, with its levels adapted and said so.
    let mut small = Image::new(8, 8).unwrap();
    small.fill_rect(2, 2, 4, 4, [1.0, 1.0, 1.0]);
    let a = analyse(&small, &Params::default()).unwrap();
    assert!(a.scales.note().is_some());
    assert!(
        a.saliency(&Bias::default())
            .map
            .data
            .iter()
            .all(|v| v.is_finite())
    );
    // Grey: no colour contrast at all, still a map from intensity and orientation.
    let mut grey = Image::new(64, 64).unwrap();
    grey.fill_rect(0, 0, 64, 64, [0.4; 3]);
    grey.fill_rect(40, 10, 48, 18, [0.9; 3]);
    let a = analyse(&grey, &Params::default()).unwrap();
    let s = a.saliency(&Bias::default());
    let f = s.fixations(1)[0];
    assert!(f.contributions[1] == 0.0, "{f:?}");
    assert!(
        (f.x - 44.0).abs() < 10.0 && (f.y - 14.0).abs() < 10.0,
        "{f:?}"
    );
    assert_eq!(Scales::for_size(640, 480).unwrap().note(), None);
}

fn fnv(values: impl Iterator<Item = f32>) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

fn fixed_image() -> Image {
    let scene = Scene {
        tiles: [
            Tile {
                content: Content::Building,
                style: 11,
            },
            Tile {
                content: Content::Road,
                style: 12,
            },
            Tile {
                content: Content::LightFront(Lamp::Red),
                style: 13,
            },
            Tile {
                content: Content::Billboard(Lamp::Green),
                style: 14,
            },
            Tile {
                content: Content::Road,
                style: 15,
            },
            Tile {
                content: Content::Car,
                style: 16,
            },
        ],
    };
    render(&scene, &RenderParams::default(), 99).unwrap().0
}

#[test]
fn golden_digest_of_saliency_and_gist() {
    // Guards against silent drift of the model's numbers (issue 3). If a change
    // to the model is intended, print the new digests and update them here.
    let img = fixed_image();
    let a = analyse(&img, &Params::default()).unwrap();
    let s = a.saliency(&Bias::default());
    let g = gist::gist(&a);
    let (ds, dg) = (fnv(s.map.data.iter().copied()), fnv(g.iter().copied()));
    println!("saliency {ds:#018x} gist {dg:#018x}");
    assert_eq!(g.len(), 544);
    assert_eq!((ds, dg), (GOLDEN_SALIENCY, GOLDEN_GIST));
}

const GOLDEN_SALIENCY: u64 = 8099820405644271071;
const GOLDEN_GIST: u64 = 1742358975143018693;

#[test]
fn rendering_is_determined_by_its_seed() {
    let a = fixed_image();
    let b = fixed_image();
    assert_eq!(a, b);
    let scene = glance_vision::render::random_scene(5, 0.5, 0.5);
    let p = RenderParams::default();
    let (x, tx) = render(&scene, &p, 1).unwrap();
    let (y, ty) = render(&scene, &p, 2).unwrap();
    assert_eq!(tx, ty);
    assert_ne!(x, y, "another frame seed gives other noise");
}

#[test]
fn the_spatial_prior_puts_the_aoi_on_the_light_despite_a_more_salient_billboard() {
    let p = RenderParams::default();
    let ap = recognise::AttendParams::new(p.tile);
    let mut billboard_wins = 0;
    for seed in 0..80u64 {
        // A dim green light on FR; red billboards on FF and L, a car on R.
        let scene = Scene {
            tiles: [
                Tile {
                    content: Content::Building,
                    style: seed * 7 + 1,
                },
                Tile {
                    content: Content::Billboard(Lamp::Red),
                    style: seed * 7 + 2,
                },
                Tile {
                    content: Content::LightFront(Lamp::Green),
                    style: seed * 7 + 3,
                },
                Tile {
                    content: Content::Billboard(Lamp::Green),
                    style: seed * 7 + 4,
                },
                Tile {
                    content: Content::Road,
                    style: seed * 7 + 5,
                },
                Tile {
                    content: Content::Car,
                    style: seed * 7 + 6,
                },
            ],
        };
        let (img, _) = render(&scene, &p, seed).unwrap();
        let a = analyse(&img, &Params::default()).unwrap();
        let (bu_tile, _) = recognise::attend_bottom_up(&a, &ap);
        if bu_tile == 2 {
            continue;
        }
        billboard_wins += 1;
        let (td_tile, aoi) = recognise::attend_top_down(&a, 2, &ap);
        assert_eq!(
            td_tile, 2,
            "seed {seed}: bottom-up winner on tile {bu_tile}"
        );
        assert!(!aoi.intersect(&tile_rect(2, p.tile)).is_empty());
        // The AOI holds the lit disc: the recogniser's green statistic is there.
        let f = recognise::aoi_features(&img, aoi);
        assert!(f[2] > 0.01, "seed {seed}: {f:?}");
    }
    // Layouts where a distractor wins bottom-up must exist, or the test means nothing.
    assert!(
        billboard_wins >= 10,
        "a distractor won bottom-up on {billboard_wins} of 80"
    );
}

/// Why the top-down bias matters: with a lit light on `FR` and a distractor
/// (a red or green billboard, or a bright car) on every other tile, the
/// unbiased saliency map's winner misses the light on a share of the scenes,
/// while the spatial prior on `FR` always finds it. Measured on 400 scenes:
/// bottom-up 347/400 (86.8%), top-down 400/400. In the agent's own scenes
/// at a crossing the other tiles are mostly road, and there the unbiased
/// winner is the light almost always (see docs/visual.md).
#[test]
fn competing_distractors_draw_bottom_up_attention_off_the_light_but_not_top_down() {
    use glance_vision::recognise::{AttendParams, attend_bottom_up, attend_top_down};
    use glance_vision::render::{building_or_distractor, random_scene, render_into};
    use glance_vision::rng::SplitMix;
    let p = RenderParams::default();
    let (w, h) = p.size();
    let mut img = Image::new(w, h).unwrap();
    let ap = AttendParams::new(p.tile);
    let (mut bottom_up, mut top_down) = (0, 0);
    let n = 400;
    for i in 0..n {
        let mut s = SplitMix(i * 7919 + 1);
        let mut scene = random_scene(i, 0.0, 1.0);
        for tile in scene.tiles.iter_mut() {
            tile.content = building_or_distractor(&mut s, 1.0);
        }
        let lamp = if i % 2 == 0 { Lamp::Red } else { Lamp::Green };
        scene.tiles[2].content = Content::LightFront(lamp);
        render_into(&scene, &p, i, &mut img);
        let a = analyse(&img, &Params::default()).unwrap();
        bottom_up += (attend_bottom_up(&a, &ap).0 == 2) as u64;
        top_down += (attend_top_down(&a, 2, &ap).0 == 2) as u64;
    }
    println!("AOI on the light: bottom-up {bottom_up}/{n}, top-down {top_down}/{n}");
    assert!(top_down * 100 >= 99 * n, "top-down {top_down}/{n}");
    assert!(bottom_up * 100 <= 93 * n, "bottom-up {bottom_up}/{n}");
}
