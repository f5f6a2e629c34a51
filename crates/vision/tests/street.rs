//! The sensor on maps with road users: cars drawn in the lane of their
//! direction of travel, crossings and pedestrians, each with its ground truth.

use glance_vision::render::{
    Axis, CarSprite, Content, RenderParams, Scene, SignClass, Tile, Travel, random_street_scene,
    render, tile_rect,
};

fn scene_with(content: Content) -> Scene {
    let mut tiles = [Tile {
        content: Content::Road,
        style: 0,
    }; 6];
    for (i, t) in tiles.iter_mut().enumerate() {
        t.style = 100 + i as u64;
    }
    tiles[4].content = content;
    Scene { tiles }
}

/// The pixels of tile F (index 4) that differ from the plain-road rendering.
fn changed(content: Content) -> Vec<(usize, usize)> {
    let p = RenderParams::clean(32);
    let (plain, _) = render(&scene_with(Content::Road), &p, 1).unwrap();
    let (img, truth) = render(&scene_with(content), &p, 1).unwrap();
    assert_eq!(truth[4], content);
    let r = tile_rect(4, 32);
    let mut out = Vec::new();
    for y in 0..img.height {
        for x in 0..img.width {
            let (a, b) = (img.get(x, y), plain.get(x, y));
            if a != b {
                assert!(r.contains(x as f32, y as f32), "drawn outside its tile");
                out.push((x - r.x0, y - r.y0));
            }
        }
    }
    out
}

#[test]
fn a_car_drives_in_the_right_hand_half_of_its_tile_clear_of_the_edge() {
    for travel in Travel::ALL {
        let content = Content::Cars {
            cars: [Some(CarSprite { travel, paint: 3 }), None],
            crossing: None,
        };
        let px = changed(content);
        assert!(px.len() > 100, "{travel:?}: {} pixels", px.len());
        let inside = |&(x, y): &(usize, usize)| match travel {
            Travel::Up => x >= 16,
            Travel::Down => x < 16,
            Travel::Right => y >= 16,
            Travel::Left => y < 16,
        };
        assert!(px.iter().all(inside), "{travel:?}: outside its lane");
        assert!(
            px.iter()
                .all(|&(x, y)| (3..29).contains(&x) && (3..29).contains(&y)),
            "{travel:?}: touches the tile's rim"
        );
    }
    // Two cars, oncoming: both halves.
    let both = changed(Content::Cars {
        cars: [
            Some(CarSprite {
                travel: Travel::Up,
                paint: 0,
            }),
            Some(CarSprite {
                travel: Travel::Down,
                paint: 1,
            }),
        ],
        crossing: None,
    });
    assert!(both.iter().any(|p| p.0 < 16) && both.iter().any(|p| p.0 >= 16));
}

#[test]
fn crossings_pedestrians_and_their_ground_truth() {
    let empty = Content::Crossing {
        road: Axis::Vertical,
        pedestrian: false,
    };
    let busy = Content::Crossing {
        road: Axis::Vertical,
        pedestrian: true,
    };
    let stripes = changed(empty);
    let with = changed(busy);
    assert!(stripes.len() > 100 && with.len() > stripes.len());
    // Stripes run along a vertical road: four bars, so columns alternate.
    let cols: std::collections::BTreeSet<usize> = stripes.iter().map(|p| p.0).collect();
    assert!(cols.len() >= 12 && cols.len() <= 20, "{cols:?}");
    let across = changed(Content::Crossing {
        road: Axis::Horizontal,
        pedestrian: false,
    });
    let rows: std::collections::BTreeSet<usize> = across.iter().map(|p| p.1).collect();
    assert_eq!(rows.len(), cols.len());
    // Road users are on the road; only the road users are their classes.
    for (c, class) in [
        (empty, SignClass::None),
        (busy, SignClass::Pedestrian),
        (
            Content::Cars {
                cars: [None; 2],
                crossing: Some(Axis::Vertical),
            },
            SignClass::Car,
        ),
        (Content::Car, SignClass::None),
    ] {
        assert_eq!(c.class(), class, "{c:?}");
        assert_eq!(c.occupied(), c == Content::Car, "{c:?}");
    }
}

#[test]
fn street_scenes_hold_every_kind_and_render_the_same_twice() {
    let mut kinds = [0u32; 10];
    for seed in 0..400 {
        let scene = random_street_scene(seed, 0.5, 0.5);
        for t in scene.tiles {
            kinds[t.content.kind()] += 1;
        }
    }
    assert!(kinds.iter().all(|&n| n > 20), "{kinds:?}");
    let scene = random_street_scene(9, 0.5, 0.5);
    let p = RenderParams::default();
    let (a, _) = render(&scene, &p, 4).unwrap();
    let (b, _) = render(&scene, &p, 4).unwrap();
    assert_eq!(a, b);
}
