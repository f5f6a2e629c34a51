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
    /// A building with a bright car parked in front (a distractor).
    Car,
}

/// The three things higher vision tells apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SignClass {
    None = 0,
    Red = 1,
    Green = 2,
}

impl SignClass {
    pub const ALL: [SignClass; 3] = [SignClass::None, SignClass::Red, SignClass::Green];

    pub fn name(self) -> &'static str {
        ["none", "red", "green"][self as usize]
    }
}

impl Content {
    /// Every kind, in a fixed order (the recogniser's sub-classes).
    pub const KINDS: [Content; 8] = [
        Content::Road,
        Content::Building,
        Content::LightFront(Lamp::Red),
        Content::LightFront(Lamp::Green),
        Content::LightBack,
        Content::Billboard(Lamp::Red),
        Content::Billboard(Lamp::Green),
        Content::Car,
    ];

    /// Index in [`Content::KINDS`].
    pub fn kind(self) -> usize {
        // KINDS lists every variant, so the search always finds it.
        Content::KINDS.iter().position(|k| *k == self).unwrap_or(0)
    }

    /// Whether the tile is occupied (a building of any sort).
    pub fn occupied(self) -> bool {
        self != Content::Road
    }

    /// The readable sign on this tile.
    pub fn sign(self) -> SignClass {
        match self {
            Content::LightFront(Lamp::Red) => SignClass::Red,
            Content::LightFront(Lamp::Green) => SignClass::Green,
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
        if tile.content == Content::Road {
            let g = 0.30 + 0.05 * s.unit();
            img.fill_rect(ox, oy, ox + t, oy + t, [g, g, g * 1.03]);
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
