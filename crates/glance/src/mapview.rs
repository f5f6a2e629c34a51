//! Drawing a map for a person: in the terminal (with colour on a TTY) and as a PNG,
//! and the top-down frames of a replay: the whole map drawn with the visual
//! sensor's tiles (crates/vision `render`), the lights in their current phases,
//! the agent, its six-cell field of view and the cell it attends.

use std::path::Path;

use anyhow::{Context, Result};
use glance_vision::Image;
use glance_vision::render::{Content, Lamp, RenderParams, Scene, render_into, tile_rect};
use glance_vision::rng::mix;
use glance_world::{Attention, Heading, Location, Map, SignValue, Tile, World, WorldState};
use image::{Rgb, RgbImage};

/// The heading of the approach a light governs (and faces), if it governs one.
fn light_heading(map: &Map, pos: glance_world::Pos) -> Option<Heading> {
    map.governed_by(pos).first().map(|(_, h)| *h)
}

/// The map as text: `#` building, `.` road, `S` start, and each light as an
/// arrow pointing the way of the traffic it governs. With `color`, ANSI colours.
pub fn render_text(map: &Map, color: bool) -> String {
    let mut out = String::new();
    for r in 0..map.height() as i32 {
        for c in 0..map.width() as i32 {
            let pos = (r, c);
            let start = map.starts().contains(&pos);
            let (ch, style) = match map.tile(pos) {
                Tile::Building => ('#', "\x1b[90m"),
                Tile::Road if start => ('S', "\x1b[1;36m"),
                Tile::Road => ('.', "\x1b[37m"),
                Tile::Light => (
                    match light_heading(map, pos) {
                        Some(Heading::N) => '↑',
                        Some(Heading::E) => '→',
                        Some(Heading::S) => '↓',
                        Some(Heading::W) => '←',
                        None => 'T',
                    },
                    "\x1b[1;33m",
                ),
            };
            if color {
                out.push_str(style);
                out.push(ch);
                out.push_str("\x1b[0m");
            } else {
                out.push(ch);
            }
        }
        out.push('\n');
    }
    out
}

/// A one-paragraph summary: size, intersections, lights, starts.
pub fn summary(map: &Map) -> String {
    let roads = map.roads();
    let crosses = roads
        .iter()
        .filter(|p| map.road_neighbours(**p) == 4)
        .count();
    let threes = roads
        .iter()
        .filter(|p| map.road_neighbours(**p) == 3)
        .count();
    let turns = roads
        .iter()
        .filter(|&&(r, c)| {
            map.road_neighbours((r, c)) == 2
                && !(map.is_road((r - 1, c)) && map.is_road((r + 1, c)))
                && !(map.is_road((r, c - 1)) && map.is_road((r, c + 1)))
        })
        .count();
    let lights = map.lights().len();
    format!(
        "{}: {} × {} cells, {} road cells, {crosses} cross(es), {threes} three-way(s), {turns} turn(s), {lights} traffic light(s){}",
        map.name,
        map.width(),
        map.height(),
        roads.len(),
        if map.starts().is_empty() {
            String::new()
        } else {
            format!(", {} start cell(s)", map.starts().len())
        }
    )
}

/// Pixels per cell in map images.
pub const CELL_PX: u32 = 20;

/// Draw the map top-down into an image: roads light grey, buildings dark, lights
/// amber with a dark arrow toward the way of the traffic they govern, starts teal.
pub fn render_image(map: &Map) -> RgbImage {
    let (w, h) = (map.width() as u32 * CELL_PX, map.height() as u32 * CELL_PX);
    let mut img = RgbImage::from_pixel(w, h, Rgb([60, 60, 70]));
    for pos in map.cells() {
        let (x0, y0) = (pos.1 as u32 * CELL_PX, pos.0 as u32 * CELL_PX);
        let tile = map.tile(pos);
        let base = match tile {
            Tile::Building => Rgb([70, 74, 88]),
            Tile::Road if map.starts().contains(&pos) => Rgb([150, 210, 205]),
            Tile::Road => Rgb([222, 222, 215]),
            Tile::Light => Rgb([235, 170, 40]),
        };
        for dy in 0..CELL_PX {
            for dx in 0..CELL_PX {
                let edge = dx == 0 || dy == 0;
                let px = if edge && tile != Tile::Road {
                    Rgb([50, 52, 62])
                } else {
                    base
                };
                img.put_pixel(x0 + dx, y0 + dy, px);
            }
        }
        if tile == Tile::Light
            && let Some(hd) = light_heading(map, pos)
        {
            // A triangle pointing along the governed heading.
            let c = CELL_PX as i32 / 2;
            for dy in 0..CELL_PX as i32 {
                for dx in 0..CELL_PX as i32 {
                    // Coordinates along (u) and across (v) the heading.
                    let (fy, fx) = hd.forward();
                    let (ry, rx) = hd.right();
                    let u = (dy - c) * fy + (dx - c) * fx;
                    let v = (dy - c) * ry + (dx - c) * rx;
                    if u.abs() <= 6 && v.abs() <= (6 - u) / 2 {
                        img.put_pixel(x0 + dx as u32, y0 + dy as u32, Rgb([40, 30, 10]));
                    }
                }
            }
        }
    }
    img
}

/// Write the map image as a PNG.
pub fn write_png(map: &Map, path: &Path) -> Result<()> {
    render_image(map)
        .save(path)
        .with_context(|| format!("{}: cannot write the PNG", path.display()))
}

/// Side of a map cell in the top-down render, in pixels.
pub const FRAME_TILE: u32 = 32;

/// The seed of the buildings' looks: the visual pipeline's, so that a building
/// looks the same in the top-down map as in the agent's field of view.
const STYLE_SEED: u64 = 0x5eed;

const FOV_COLOUR: Rgb<u8> = Rgb([40, 210, 255]);
const ATTEND_COLOUR: Rgb<u8> = Rgb([255, 214, 0]);
const AGENT_COLOUR: Rgb<u8> = Rgb([255, 120, 30]);
const OUTLINE: Rgb<u8> = Rgb([20, 20, 24]);

/// The whole map top-down at one moment: the lights in their current phases
/// (each lit as its governed approach sees it), the agent (cell and heading),
/// its six-cell field of view outlined and the attended cell highlighted.
pub fn render_frame(map: &Map, world: &World, ws: &WorldState, attended: Attention) -> RgbImage {
    Canvas::new(map).frame(world, ws, attended)
}

/// The map drawn once with the visual sensor's tiles; each frame copies it and
/// adds what changes (lights, agent, field of view). Build one per replay.
pub struct Canvas {
    base: RgbImage,
    /// Every light's cell with its tile lit red and lit green.
    lights: Vec<(glance_world::Pos, [RgbImage; 2])>,
}

impl Canvas {
    /// Render every cell of `map` with the visual sensor's tiles (noise-free).
    pub fn new(map: &Map) -> Canvas {
        let t = FRAME_TILE;
        let mut base = RgbImage::new(map.width() as u32 * t, map.height() as u32 * t);
        let cells: Vec<_> = map.cells().collect();
        let mut tiles = Vec::with_capacity(cells.len() + 8);
        for &pos in &cells {
            let style = mix(&[STYLE_SEED, pos.0 as u64, pos.1 as u64]);
            match map.tile(pos) {
                Tile::Road => tiles.push((Content::Road, style)),
                Tile::Building => tiles.push((Content::Building, style)),
                Tile::Light => {
                    tiles.push((Content::LightFront(Lamp::Red), style));
                    tiles.push((Content::LightFront(Lamp::Green), style));
                }
            }
        }
        let mut rendered = render_tiles(&tiles).into_iter();
        let mut next = || rendered.next().unwrap_or_else(|| RgbImage::new(t, t));
        let mut lights = Vec::new();
        for &pos in &cells {
            let tile = next();
            let (x, y) = cell_xy(pos);
            image::imageops::replace(&mut base, &tile, x, y);
            if map.tile(pos) == Tile::Light {
                lights.push((pos, [tile, next()]));
            }
        }
        for &pos in &cells {
            if map.is_road(pos) {
                road_markings(&mut base, map, pos);
            }
        }
        Canvas { base, lights }
    }

    /// One frame: the lights as `ws` has them, the agent, its field of view
    /// and the `attended` cell.
    pub fn frame(&self, world: &World, ws: &WorldState, attended: Attention) -> RgbImage {
        let mut img = self.base.clone();
        for (pos, lit) in &self.lights {
            let green = world.light_value_at(ws, *pos) == Some(SignValue::Green);
            let (x, y) = cell_xy(*pos);
            image::imageops::replace(&mut img, &lit[green as usize], x, y);
        }
        let (pos, heading) = world.pose(ws.pose);
        let fov = Location::ALL.map(|loc| world.cell_at(ws.pose, loc));
        let (r0, r1) = (fov.iter().map(|p| p.0).min(), fov.iter().map(|p| p.0).max());
        let (c0, c1) = (fov.iter().map(|p| p.1).min(), fov.iter().map(|p| p.1).max());
        if let (Some(r0), Some(r1), Some(c0), Some(c1)) = (r0, r1, c0, c1) {
            let t = FRAME_TILE as i64;
            let (x0, y0) = (c0 as i64 * t, r0 as i64 * t);
            let (x1, y1) = ((c1 as i64 + 1) * t, (r1 as i64 + 1) * t);
            blend_rect(&mut img, x0, y0, x1, y1, FOV_COLOUR, 0.12);
            outline_rect(&mut img, x0, y0, x1, y1, 2, FOV_COLOUR);
        }
        if let Some(loc) = attended.0 {
            let (x, y) = cell_xy(world.cell_at(ws.pose, loc));
            let t = FRAME_TILE as i64;
            blend_rect(&mut img, x, y, x + t, y + t, ATTEND_COLOUR, 0.30);
            outline_rect(
                &mut img,
                x - 1,
                y - 1,
                x + t + 1,
                y + t + 1,
                3,
                ATTEND_COLOUR,
            );
        }
        draw_agent(&mut img, pos, heading);
        img
    }
}

/// The top-left pixel of a map cell.
fn cell_xy(pos: glance_world::Pos) -> (i64, i64) {
    (
        pos.1 as i64 * FRAME_TILE as i64,
        pos.0 as i64 * FRAME_TILE as i64,
    )
}

/// Render tiles with the sensor, six to a field-of-view image, noise-free.
fn render_tiles(tiles: &[(Content, u64)]) -> Vec<RgbImage> {
    let t = FRAME_TILE as usize;
    let params = RenderParams::clean(t);
    let (w, h) = params.size();
    let mut out = Vec::with_capacity(tiles.len());
    let Ok(mut img) = Image::new(w, h) else {
        return out;
    };
    for chunk in tiles.chunks(6) {
        let mut scene = Scene {
            tiles: [glance_vision::render::Tile {
                content: Content::Road,
                style: 0,
            }; 6],
        };
        for (slot, &(content, style)) in scene.tiles.iter_mut().zip(chunk) {
            *slot = glance_vision::render::Tile { content, style };
        }
        render_into(&scene, &params, 0, &mut img);
        for i in 0..chunk.len() {
            let r = tile_rect(i, t);
            let mut tile = RgbImage::new(t as u32, t as u32);
            for (x, y, px) in tile.enumerate_pixels_mut() {
                let [r8, g8, b8] = img
                    .get(r.x0 + x as usize, r.y0 + y as usize)
                    .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
                *px = Rgb([r8, g8, b8]);
            }
            out.push(tile);
        }
    }
    out
}

/// Dashed centre lines from a road cell toward each road neighbour, so that the
/// network reads at a glance.
fn road_markings(img: &mut RgbImage, map: &Map, pos: glance_world::Pos) {
    let t = FRAME_TILE as i64;
    let (x, y) = cell_xy(pos);
    let (cx, cy) = (x + t / 2, y + t / 2);
    let paint = Rgb([205, 200, 170]);
    for hd in Heading::ALL {
        let (dr, dc) = hd.forward();
        if !map.is_road((pos.0 + dr, pos.1 + dc)) {
            continue;
        }
        for k in 0..=t / 2 {
            if (k / 4) % 2 == 1 {
                continue;
            }
            let (px, py) = (cx + dc as i64 * k, cy + dr as i64 * k);
            fill_rect(img, px - 1, py - 1, px + 1, py + 1, paint);
        }
    }
    if map.starts().contains(&pos) {
        fill_rect(img, cx - 3, cy - 3, cx + 3, cy + 3, Rgb([120, 220, 210]));
    }
}

/// The agent: an arrow-head pointing along its heading, outlined.
fn draw_agent(img: &mut RgbImage, pos: glance_world::Pos, heading: Heading) {
    let t = FRAME_TILE as i64;
    let (x0, y0) = cell_xy(pos);
    let c = t / 2;
    let (fy, fx) = heading.forward();
    let (ry, rx) = heading.right();
    for dy in 0..t {
        for dx in 0..t {
            // Along (u, forward positive) and across (v) the heading.
            let u = (dy - c) * fy as i64 + (dx - c) * fx as i64;
            let v = (dy - c) * ry as i64 + (dx - c) * rx as i64;
            let reach = t * 2 / 5;
            // A triangle: tip at u = reach, base at u = -reach, half-width reach·0.8.
            let half = (reach - u) * 2 / 5;
            if u.abs() <= reach && v.abs() <= half {
                let edge = u.abs() >= reach - 1 || v.abs() >= half - 1;
                let px = if edge { OUTLINE } else { AGENT_COLOUR };
                put(img, x0 + dx, y0 + dy, px);
            }
        }
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, px: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, px);
    }
}

fn fill_rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, px: Rgb<u8>) {
    for y in y0..y1 {
        for x in x0..x1 {
            put(img, x, y, px);
        }
    }
}

/// Mix `colour` into a rectangle with weight `a`.
fn blend_rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, colour: Rgb<u8>, a: f32) {
    for y in y0.max(0)..y1.min(img.height() as i64) {
        for x in x0.max(0)..x1.min(img.width() as i64) {
            let p = img.get_pixel_mut(x as u32, y as u32);
            for k in 0..3 {
                p.0[k] = (p.0[k] as f32 * (1.0 - a) + colour.0[k] as f32 * a + 0.5) as u8;
            }
        }
    }
}

/// A rectangle's border, `width` pixels inside `[x0, x1) × [y0, y1)`.
fn outline_rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, width: i64, px: Rgb<u8>) {
    fill_rect(img, x0, y0, x1, y0 + width, px);
    fill_rect(img, x0, y1 - width, x1, y1, px);
    fill_rect(img, x0, y0, x0 + width, y1, px);
    fill_rect(img, x1 - width, y0, x1, y1, px);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(name: &str) -> (Map, World) {
        let map = glance_world::builtin(name)
            .expect("built-in map")
            .expect("valid map");
        let world = World::new(map.clone(), 0.1);
        (map, world)
    }

    #[test]
    fn frame_shows_agent_fov_attention_and_light_phase() {
        let (map, world) = world("c");
        let mut ws = world.initial_state();
        let plain = render_frame(&map, &world, &ws, Attention::NULL);
        let t = FRAME_TILE;
        assert_eq!(
            plain.dimensions(),
            (map.width() as u32 * t, map.height() as u32 * t)
        );
        // Attending a cell changes that cell's pixels and no cell outside the FOV.
        let looked = render_frame(&map, &world, &ws, Attention(Some(Location::FR)));
        let fr = world.cell_at(ws.pose, Location::FR);
        let changed = |a: &RgbImage, b: &RgbImage, pos: glance_world::Pos| {
            let (x, y) = cell_xy(pos);
            (0..t).any(|dy| {
                (0..t).any(|dx| {
                    a.get_pixel(x as u32 + dx, y as u32 + dy)
                        != b.get_pixel(x as u32 + dx, y as u32 + dy)
                })
            })
        };
        assert!(changed(&plain, &looked, fr));
        let fov = Location::ALL.map(|l| world.cell_at(ws.pose, l));
        for pos in map.cells() {
            if !fov.contains(&pos) && changed(&plain, &looked, pos) {
                // The attended outline may spill one pixel into a neighbour.
                let near = (pos.0 - fr.0).abs() <= 1 && (pos.1 - fr.1).abs() <= 1;
                assert!(near, "attention changed cell {pos:?}, far from FR {fr:?}");
            }
        }
        // Flipping a light's phase redraws its tile.
        let light = world.light_cells()[0];
        let before = world.light_value_at(&ws, light);
        let other = if before == Some(SignValue::Red) {
            SignValue::Green
        } else {
            SignValue::Red
        };
        assert!(world.set_light(&mut ws, light, other));
        let flipped = render_frame(&map, &world, &ws, Attention::NULL);
        assert!(changed(&plain, &flipped, light));
        // The agent's cell holds its colour.
        let (ax, ay) = cell_xy(world.pose(ws.pose).0);
        let c = t / 2;
        assert_eq!(*plain.get_pixel(ax as u32 + c, ay as u32 + c), AGENT_COLOUR);
        // Deterministic.
        assert_eq!(
            plain,
            render_frame(&map, &world, &world.initial_state(), Attention::NULL)
        );
    }

    #[test]
    fn agent_arrow_points_along_heading() {
        let (map, world) = world("a");
        // Find a pose heading east and one heading west; the tip lies on the heading's side.
        for hd in [Heading::E, Heading::W, Heading::N, Heading::S] {
            let Some(pose) = map.roads().into_iter().find_map(|p| world.pose_id(p, hd)) else {
                continue;
            };
            let mut ws = world.initial_state();
            world.place(&mut ws, pose);
            let img = render_frame(&map, &world, &ws, Attention::NULL);
            let (x, y) = cell_xy(world.pose(pose).0);
            let t = FRAME_TILE as i64;
            let (fy, fx) = hd.forward();
            let c = t / 2;
            let ahead = (
                x + c + fx as i64 * (t * 3 / 10),
                y + c + fy as i64 * (t * 3 / 10),
            );
            let behind = (
                x + c - fx as i64 * (t * 3 / 10),
                y + c - fy as i64 * (t * 3 / 10),
            );
            let px = |(x, y): (i64, i64)| *img.get_pixel(x as u32, y as u32);
            assert!(
                px(behind) == AGENT_COLOUR && px(ahead) != AGENT_COLOUR,
                "heading {hd:?}: the arrow's wide base is behind, its narrow tip ahead"
            );
        }
    }
}
