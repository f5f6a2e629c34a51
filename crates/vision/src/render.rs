//! The visual sensor: the agent's field of view rendered as an RGB image of
//! 2 rows × 3 tiles (far row `FL FF FR`, near row `L F R`), every image with its
//! ground truth.
//!
//! Roads are plain asphalt; buildings have a seeded facade colour and window
//! grid; a traffic light facing the agent is a dark housing with one lit disc
//! (red above, green below) at a seeded place on its tile; a light facing away
//! shows the dark back of its housing; distractors on buildings are red or
//! green billboards and bright cars. Each frame has its own brightness factor
//! and pixel noise. The same scene and seed give the same image, bit for bit.
//!
//! On maps with other road users, road tiles can also hold what is on them
//! (a world without road users never makes these): cars seen from above, each
//! in the right-hand half of its tile for its direction of travel (so
//! oncoming cars pass in the other half), crossings marked with zebra stripes
//! along the road, and a pedestrian on a crossing. A car parked in front of a
//! building ([`Content::Car`], a distractor) is not a road user: it stands on
//! a façade, a road user on asphalt.

use crate::rng::{SplitMix, hash32, mix};
use crate::{Image, Rect, VisionError};

/// A lit lamp or a billboard's colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lamp {
    Red,
    Green,
}

/// What a tile holds: the renderer's ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Content {
    /// Open road (occupancy 0).
    Road,
    /// A plain building.
    Building,
    /// A building carrying a traffic light that faces the agent, lit as given.
    LightFront(Lamp),
    /// A building carrying a traffic light that faces away: its dark back.
    LightBack,
    /// A building carrying a billboard of this colour (a distractor).
    Billboard(Lamp),
    /// A building with a bright car parked in front (a distractor, not a road user).
    Car,
    /// A road tile with one or two cars on it (maps with road users), on a
    /// crossing's stripes when `crossing` says which way the road runs.
    Cars {
        /// One per lane; a junction cell holds one car at most.
        cars: [Option<CarSprite>; 2],
        /// The road's direction in the image, when the tile is a crossing.
        crossing: Option<Axis>,
    },
    /// A crossing (zebra stripes along a road running as given), with or
    /// without a pedestrian on it (maps with road users).
    Crossing { road: Axis, pedestrian: bool },
}

/// Which way a road runs across a tile, in the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Up and down the image (along the agent's heading).
    Vertical,
    /// Across the image.
    Horizontal,
}

/// Which way a car drives, in the image: up is the agent's heading.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Travel {
    /// Away from the agent (up the image), in the right half of its tile.
    Up = 0,
    /// To the agent's right, in the lower half.
    Right = 1,
    /// Toward the agent (oncoming), in the left half.
    Down = 2,
    /// To the agent's left, in the upper half.
    Left = 3,
}

impl Travel {
    /// The four directions, clockwise from up.
    pub const ALL: [Travel; 4] = [Travel::Up, Travel::Right, Travel::Down, Travel::Left];
}

/// A car on a road tile: which way it drives and its paint (an index into the
/// renderer's palette, taken modulo its length).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CarSprite {
    pub travel: Travel,
    pub paint: u8,
}

/// What higher vision tells apart: no sign, a red or a green light (the
/// paper's three), and on maps with road users a car or a pedestrian.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SignClass {
    None = 0,
    Red = 1,
    Green = 2,
    /// A car on a road tile (a road user).
    Car = 3,
    /// A pedestrian on a crossing.
    Pedestrian = 4,
}

impl SignClass {
    /// Every class, in index order.
    pub const ALL: [SignClass; 5] = [
        SignClass::None,
        SignClass::Red,
        SignClass::Green,
        SignClass::Car,
        SignClass::Pedestrian,
    ];
    /// How many classes there are.
    pub const COUNT: usize = 5;

    pub fn name(self) -> &'static str {
        ["none", "red", "green", "car", "pedestrian"][self as usize]
    }
}

impl Content {
    /// One of each kind, in a fixed order (the index of [`Content::kind`]).
    pub const KINDS: [Content; 10] = [
        Content::Road,
        Content::Building,
        Content::LightFront(Lamp::Red),
        Content::LightFront(Lamp::Green),
        Content::LightBack,
        Content::Billboard(Lamp::Red),
        Content::Billboard(Lamp::Green),
        Content::Car,
        Content::Cars {
            cars: [
                Some(CarSprite {
                    travel: Travel::Up,
                    paint: 0,
                }),
                None,
            ],
            crossing: None,
        },
        Content::Crossing {
            road: Axis::Vertical,
            pedestrian: false,
        },
    ];

    /// Index of this content's kind in [`Content::KINDS`] (cars of any
    /// number, direction and paint are one kind; so are crossings).
    pub fn kind(self) -> usize {
        match self {
            Content::Cars { .. } => 8,
            Content::Crossing { .. } => 9,
            // The other kinds are listed as they are.
            other => Content::KINDS.iter().position(|k| *k == other).unwrap_or(0),
        }
    }

    /// Whether the tile is occupied (a building of any sort); road users are on roads.
    pub fn occupied(self) -> bool {
        !matches!(
            self,
            Content::Road | Content::Cars { .. } | Content::Crossing { .. }
        )
    }

    /// What higher vision should read on this tile: a light facing the agent
    /// by its colour, a car on the road, a pedestrian, else none (a parked car
    /// or a billboard on a building is none).
    pub fn class(self) -> SignClass {
        match self {
            Content::LightFront(Lamp::Red) => SignClass::Red,
            Content::LightFront(Lamp::Green) => SignClass::Green,
            Content::Cars { .. } => SignClass::Car,
            Content::Crossing {
                pedestrian: true, ..
            } => SignClass::Pedestrian,
            _ => SignClass::None,
        }
    }
}

/// One tile of the field of view: what it holds and the seed of its looks
/// (a building keeps its colours while the agent drives past it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub content: Content,
    pub style: u64,
}

/// The six tiles, in the field-of-view order `FL FF FR L F R`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scene {
    pub tiles: [Tile; 6],
}

impl Scene {
    /// The ground truth: what each tile holds.
    pub fn truth(&self) -> [Content; 6] {
        self.tiles.map(|t| t.content)
    }

    /// Occupancy bits as the state writes them, `FL` most significant.
    pub fn occupancy(&self) -> u8 {
        self.tiles
            .iter()
            .fold(0, |acc, t| acc << 1 | t.content.occupied() as u8)
    }
}

/// How the sensor renders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderParams {
    /// Side of a tile in pixels (the image is 3 × 2 tiles).
    pub tile: usize,
    /// Standard deviation of the pixel noise (uniform, per channel).
    pub noise: f32,
    /// Range of the per-frame brightness factor.
    pub brightness: (f32, f32),
}

impl Default for RenderParams {
    fn default() -> RenderParams {
        RenderParams {
            tile: 32,
            noise: 0.03,
            brightness: (0.8, 1.2),
        }
    }
}

impl RenderParams {
    /// No noise and no brightness change.
    pub fn clean(tile: usize) -> RenderParams {
        RenderParams {
            tile,
            noise: 0.0,
            brightness: (1.0, 1.0),
        }
    }

    /// Image width and height.
    pub fn size(&self) -> (usize, usize) {
        (3 * self.tile, 2 * self.tile)
    }

    /// Check the tile size.
    pub fn validate(&self) -> Result<(), VisionError> {
        if self.tile < 8 || self.tile > 512 {
            return Err(VisionError::TileSize(self.tile));
        }
        Ok(())
    }
}

/// The pixels of field-of-view tile `i` (0..6, order `FL FF FR L F R`).
pub fn tile_rect(i: usize, tile: usize) -> Rect {
    let (row, col) = (i / 3, i % 3);
    Rect {
        x0: col * tile,
        y0: row * tile,
        x1: (col + 1) * tile,
        y1: (row + 1) * tile,
    }
}

/// The tile under image pixel (x, y).
pub fn tile_at(x: f32, y: f32, tile: usize) -> usize {
    let col = ((x.max(0.0) as usize) / tile).min(2);
    let row = ((y.max(0.0) as usize) / tile).min(1);
    row * 3 + col
}

const FACADES: [[f32; 3]; 6] = [
    [0.55, 0.46, 0.36],
    [0.63, 0.59, 0.50],
    [0.40, 0.43, 0.52],
    [0.52, 0.38, 0.32],
    [0.47, 0.47, 0.46],
    [0.60, 0.52, 0.42],
];
const CARS: [[f32; 3]; 3] = [[1.0, 0.92, 0.15], [0.97, 0.97, 0.97], [0.15, 0.92, 0.98]];

/// Render a scene into `img` (which must have the size of `params`), with
/// frame seed `seed` choosing the brightness and the noise.
pub fn render_into(scene: &Scene, params: &RenderParams, seed: u64, img: &mut Image) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: the processor has AVX2 (checked at run time just now).
        return unsafe { render_into_avx2(scene, params, seed, img) };
    }
    render_frame(scene, params, seed, img)
}

/// [`render_into`] compiled for AVX2 (see [`crate::simd`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn render_into_avx2(scene: &Scene, params: &RenderParams, seed: u64, img: &mut Image) {
    render_frame(scene, params, seed, img)
}

/// The body of [`render_into`].
#[inline(always)]
fn render_frame(scene: &Scene, params: &RenderParams, seed: u64, img: &mut Image) {
    let t = params.tile as i64;
    let tf = params.tile as f32;
    for (i, tile) in scene.tiles.iter().enumerate() {
        let r = tile_rect(i, params.tile);
        let (ox, oy) = (r.x0 as i64, r.y0 as i64);
        let mut s = SplitMix(mix(&[tile.style, 0x7173]));
        if !tile.content.occupied() {
            let g = 0.30 + 0.05 * s.unit();
            img.fill_rect(ox, oy, ox + t, oy + t, [g, g, g * 1.03]);
            if tile.content != Content::Road {
                street(img, tile.content, (ox, oy), params.tile, &mut s);
            }
            continue;
        }
        // Facade and windows.
        let base = FACADES[s.below(FACADES.len() as u64) as usize];
        let k = 0.9 + 0.2 * s.unit();
        let facade = base.map(|c| (c * k).min(1.0));
        img.fill_rect(ox, oy, ox + t, oy + t, facade);
        let pitch = (tf / (3.0 + s.below(3) as f32)).max(3.0) as i64;
        let win = (pitch as f32 * (0.4 + 0.2 * s.unit())).max(1.0) as i64;
        let window = [0.18, 0.22, 0.28];
        let mut y = oy + pitch / 3;
        while y + win <= oy + t {
            let mut x = ox + pitch / 3;
            while x + win <= ox + t {
                img.fill_rect(x, y, x + win, y + win, window);
                x += pitch;
            }
            y += pitch;
        }
        match tile.content {
            Content::LightFront(_) | Content::LightBack => {
                let hw = (0.34 * tf) as i64;
                let hh = (0.72 * tf) as i64;
                let hx = ox + 1 + s.below((t - hw - 1).max(1) as u64) as i64;
                let hy = oy + 1 + s.below((t - hh - 1).max(1) as u64) as i64;
                let back = tile.content == Content::LightBack;
                let housing = if back {
                    [0.13, 0.13, 0.14]
                } else {
                    [0.06, 0.06, 0.07]
                };
                img.fill_rect(hx, hy, hx + hw, hy + hh, housing);
                let rad = 0.32 * hw as f32;
                let cx = hx as f32 + hw as f32 / 2.0;
                let slots = [hy as f32 + hh as f32 * 0.28, hy as f32 + hh as f32 * 0.72];
                if back {
                    // The back: a mounting plate down the middle, no lamps.
                    let pw = (hw / 4).max(1);
                    img.fill_rect(
                        hx + hw / 2 - pw / 2,
                        hy + hh / 6,
                        hx + hw / 2 - pw / 2 + pw,
                        hy + hh - hh / 6,
                        [0.22, 0.22, 0.23],
                    );
                } else if let Content::LightFront(lamp) = tile.content {
                    let (lit_slot, lit) = match lamp {
                        Lamp::Red => (0, [1.0, 0.16, 0.10]),
                        Lamp::Green => (1, [0.12, 1.0, 0.35]),
                    };
                    for (j, &cy) in slots.iter().enumerate() {
                        let colour = if j == lit_slot {
                            lit
                        } else {
                            [0.16, 0.14, 0.12]
                        };
                        disc(img, cx, cy, rad, colour);
                    }
                }
            }
            Content::Billboard(lamp) => {
                let bw = (0.72 * tf) as i64;
                let bh = (0.46 * tf) as i64;
                let bx = ox + s.below((t - bw).max(1) as u64) as i64;
                let by = oy + s.below((t - bh).max(1) as u64) as i64;
                img.fill_rect(bx, by, bx + bw, by + bh, [0.95, 0.95, 0.92]);
                let colour = match lamp {
                    Lamp::Red => [0.92, 0.10, 0.10],
                    Lamp::Green => [0.10, 0.88, 0.20],
                };
                img.fill_rect(bx + 1, by + 1, bx + bw - 1, by + bh - 1, colour);
            }
            Content::Car => {
                let cw = (0.62 * tf) as i64;
                let ch = (0.28 * tf) as i64;
                let cx = ox + s.below((t - cw).max(1) as u64) as i64;
                let cy = oy + t / 3 + s.below((t - t / 3 - ch - 2).max(1) as u64) as i64;
                let colour = CARS[s.below(CARS.len() as u64) as usize];
                img.fill_rect(cx, cy, cx + cw, cy + ch, colour);
                let wr = (ch as f32 * 0.35).max(1.0);
                disc(img, (cx + cw / 4) as f32, (cy + ch) as f32, wr, [0.05; 3]);
                disc(
                    img,
                    (cx + 3 * cw / 4) as f32,
                    (cy + ch) as f32,
                    wr,
                    [0.05; 3],
                );
            }
            _ => {}
        }
    }
    // Lighting and sensor noise of this frame.
    let mut f = SplitMix(mix(&[seed, 0x6e6f]));
    let k = f.range(params.brightness.0, params.brightness.1);
    let a = params.noise * 3f32.sqrt();
    if a > 0.0 {
        // Uniform noise in [−a, a) from 24 bits of a counter-based hash per
        // pixel and channel (uniform noise of s.d. `noise`).
        let key = f.next_u64();
        let scale = 2.0 * a / (1u32 << 24) as f32;
        for (c, plane) in [&mut img.r, &mut img.g, &mut img.b].into_iter().enumerate() {
            let key = (key >> (16 * c)) as u32 ^ (c as u32).wrapping_mul(0x9e37_79b9);
            for (i, v) in plane.iter_mut().enumerate() {
                let n = (hash32(key ^ i as u32) >> 8) as i32 as f32 * scale - a;
                *v = (*v * k + n).clamp(0.0, 1.0);
            }
        }
    } else if k != 1.0 {
        for plane in [&mut img.r, &mut img.g, &mut img.b] {
            plane.iter_mut().for_each(|v| *v = (*v * k).clamp(0.0, 1.0));
        }
    }
}

/// Paints of the cars on roads: the parked distractor's three and two more.
const ROAD_CARS: [[f32; 3]; 5] = [
    [1.0, 0.92, 0.15],
    [0.97, 0.97, 0.97],
    [0.15, 0.92, 0.98],
    [0.22, 0.36, 0.92],
    [0.70, 0.72, 0.76],
];
/// Pedestrians' clothes.
const CLOTHES: [[f32; 3]; 3] = [[0.88, 0.18, 0.78], [0.50, 0.28, 0.90], [0.98, 0.66, 0.12]];
/// Car windows.
const GLASS: [f32; 3] = [0.10, 0.12, 0.16];
/// Zebra stripes.
const STRIPES: [f32; 3] = [0.82, 0.82, 0.78];

/// What stands on a road tile whose asphalt is painted: the stripes of a
/// crossing, its pedestrian, the cars. `origin` is the tile's top-left pixel;
/// `s` the tile's style stream (so that a crossing keeps its stripes and a
/// car its place in its lane while the agent drives by).
fn street(img: &mut Image, content: Content, origin: (i64, i64), tile: usize, s: &mut SplitMix) {
    let tf = tile as f32;
    let (ox, oy) = origin;
    let fill = |img: &mut Image, r: [f32; 4], rgb: [f32; 3]| {
        img.fill_rect(
            ox + r[0].round() as i64,
            oy + r[1].round() as i64,
            ox + r[2].round() as i64,
            oy + r[3].round() as i64,
            rgb,
        );
    };
    let stripes = |img: &mut Image, road: Axis| {
        // Bars along the road, one eighth of the tile wide, across a band of
        // half the tile.
        let w = tf / 8.0;
        for k in 0..4 {
            let a = w * (0.5 + 2.0 * k as f32);
            let r = [a, 0.25 * tf, a + w, 0.75 * tf];
            let r = match road {
                Axis::Vertical => r,
                Axis::Horizontal => [r[1], r[0], r[3], r[2]],
            };
            fill(img, r, STRIPES);
        }
    };
    match content {
        Content::Crossing { road, pedestrian } => {
            stripes(img, road);
            if pedestrian {
                let clothes = CLOTHES[s.below(CLOTHES.len() as u64) as usize];
                let x = tf * (0.25 + 0.5 * s.unit());
                let y = tf * (0.26 + 0.16 * s.unit());
                let (bw, bh, head) = (0.18 * tf, 0.28 * tf, 0.08 * tf);
                // Legs, body, head.
                let leg = (0.06 * tf).max(1.0);
                fill(
                    img,
                    [x - bw / 2.0, y + bh, x - bw / 2.0 + leg, y + bh + 0.14 * tf],
                    [0.12, 0.10, 0.10],
                );
                fill(
                    img,
                    [x + bw / 2.0 - leg, y + bh, x + bw / 2.0, y + bh + 0.14 * tf],
                    [0.12, 0.10, 0.10],
                );
                fill(img, [x - bw / 2.0, y, x + bw / 2.0, y + bh], clothes);
                disc(
                    img,
                    ox as f32 + x,
                    oy as f32 + y - head,
                    head,
                    [0.93, 0.76, 0.62],
                );
            }
        }
        Content::Cars { cars, crossing } => {
            if let Some(road) = crossing {
                stripes(img, road);
            }
            for car in cars.into_iter().flatten() {
                let paint = ROAD_CARS[car.paint as usize % ROAD_CARS.len()];
                // Drawn driving up the right half of the tile, then turned.
                // Clear of the tile's edge by a tenth of it, like the
                // pedestrian: the ground shows all round a road user.
                let (w, l) = (0.28 * tf, 0.60 * tf);
                let xc = tf * (0.72 + 0.04 * (s.unit() - 0.5));
                let y0 = tf * 0.1 + (tf * 0.8 - l) * s.unit();
                let turn = |r: [f32; 4]| -> [f32; 4] {
                    let [x0, y0, x1, y1] = r;
                    match car.travel {
                        Travel::Up => r,
                        Travel::Down => [tf - x1, tf - y1, tf - x0, tf - y0],
                        Travel::Right => [tf - y1, x0, tf - y0, x1],
                        Travel::Left => [y0, tf - x1, y1, tf - x0],
                    }
                };
                let (xa, xb) = (xc - w / 2.0, xc + w / 2.0);
                fill(img, turn([xa, y0, xb, y0 + l]), paint);
                fill(
                    img,
                    turn([xa + 1.0, y0 + 0.16 * l, xb - 1.0, y0 + 0.32 * l]),
                    GLASS,
                );
                fill(
                    img,
                    turn([xa + 1.0, y0 + 0.76 * l, xb - 1.0, y0 + 0.88 * l]),
                    GLASS,
                );
            }
        }
        _ => {}
    }
}

/// Render a scene as a new image with its ground truth.
pub fn render(
    scene: &Scene,
    params: &RenderParams,
    seed: u64,
) -> Result<(Image, [Content; 6]), VisionError> {
    params.validate()?;
    let (w, h) = params.size();
    let mut img = Image::new(w, h)?;
    render_into(scene, params, seed, &mut img);
    Ok((img, scene.truth()))
}

/// Paint a filled disc.
#[inline(always)]
pub fn disc(img: &mut Image, cx: f32, cy: f32, r: f32, rgb: [f32; 3]) {
    let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
    let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
            if dx * dx + dy * dy <= r * r {
                img.put(x, y, rgb);
            }
        }
    }
}

/// A random scene: each tile road or building, buildings with a light (front
/// or back) or a distractor at the given rates. For training and tests.
pub fn random_scene(seed: u64, light_p: f32, distractor_p: f32) -> Scene {
    let mut s = SplitMix(mix(&[seed, 0x5ce7e]));
    let tiles = std::array::from_fn(|_| {
        let style = s.next_u64();
        let content = if s.unit() < 0.45 {
            Content::Road
        } else if s.unit() < light_p {
            match s.below(3) {
                0 => Content::LightFront(Lamp::Red),
                1 => Content::LightFront(Lamp::Green),
                _ => Content::LightBack,
            }
        } else {
            building_or_distractor(&mut s, distractor_p)
        };
        Tile { content, style }
    });
    Scene { tiles }
}

/// A random scene of a map with road users: as [`random_scene`], but a road
/// tile holds nothing (1/8), a crossing (1/8; a pedestrian on a quarter of
/// them), a crossing with a pedestrian (2/8), or one or two cars (4/8,
/// driving any way, on a crossing now and then): the rarer a class in the
/// AOIs, the more the recogniser confuses it, so cars come often. For
/// training and tests of higher vision on such maps.
pub fn random_street_scene(seed: u64, light_p: f32, distractor_p: f32) -> Scene {
    let mut scene = random_scene(seed, light_p, distractor_p);
    let mut s = SplitMix(mix(&[seed, 0x57ee7]));
    for tile in &mut scene.tiles {
        if tile.content != Content::Road {
            continue;
        }
        let road = if s.below(2) == 0 {
            Axis::Vertical
        } else {
            Axis::Horizontal
        };
        let car = |s: &mut SplitMix| CarSprite {
            travel: Travel::ALL[s.below(4) as usize],
            paint: s.below(256) as u8,
        };
        tile.content = match s.below(8) {
            0 => Content::Road,
            1 => Content::Crossing {
                road,
                pedestrian: s.below(4) == 0,
            },
            2 | 3 => Content::Crossing {
                road,
                pedestrian: true,
            },
            _ => {
                let first = car(&mut s);
                let second = (s.below(3) == 0).then(|| {
                    // The other lane: the opposite direction.
                    CarSprite {
                        travel: Travel::ALL[(first.travel as usize + 2) % 4],
                        ..car(&mut s)
                    }
                });
                Content::Cars {
                    cars: [Some(first), second],
                    crossing: (s.below(4) == 0).then_some(road),
                }
            }
        };
    }
    scene
}

/// A plain building, or with probability `distractor_p` a red or green
/// billboard or a bright car, drawn from `r`.
pub fn building_or_distractor(r: &mut SplitMix, distractor_p: f32) -> Content {
    if r.unit() < distractor_p {
        match r.below(3) {
            0 => Content::Billboard(Lamp::Red),
            1 => Content::Billboard(Lamp::Green),
            _ => Content::Car,
        }
    } else {
        Content::Building
    }
}
