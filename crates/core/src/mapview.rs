//! Drawing a map for a person: as text (with colour on a terminal) and as a
//! picture, and the top-down frames of a replay: the whole map drawn with the
//! visual sensor's tiles (crates/vision `render`), the lights in their current
//! phases, the agent, its six-cell field of view and the cells it attends.
//!
//! It sits below the reports because Python's `rgb_array` and `ansi` renderers
//! draw with it too; pictures are plain 8-bit RGB buffers ([`Picture`]) that
//! the report crate encodes as PNG or GIF.

use glance_vision::Image;
use glance_vision::render::{Content, Lamp, RenderParams, Scene, render_into, tile_rect};
use glance_vision::rng::mix;
use glance_world::{Heading, Location, Map, SignValue, Tile, World, WorldState};

use crate::action::Look;

/// One pixel: red, green, blue.
pub type Rgb = [u8; 3];

/// An 8-bit RGB picture, row-major, three bytes a pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Picture {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl Picture {
    /// A black picture.
    pub fn new(width: u32, height: u32) -> Picture {
        Picture::from_pixel(width, height, [0, 0, 0])
    }

    /// A picture of one colour.
    pub fn from_pixel(width: u32, height: u32, px: Rgb) -> Picture {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(n * 3);
        for _ in 0..n {
            data.extend_from_slice(&px);
        }
        Picture {
            width,
            height,
            data,
        }
    }

    /// A picture from its bytes (`width × height × 3`); `None` when they do not fit.
    pub fn from_raw(width: u32, height: u32, data: Vec<u8>) -> Option<Picture> {
        (data.len() == width as usize * height as usize * 3).then_some(Picture {
            width,
            height,
            data,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// (width, height).
    pub fn dimensions(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The bytes, row-major RGB.
    pub fn as_raw(&self) -> &[u8] {
        &self.data
    }

    /// The bytes, row-major RGB.
    pub fn into_raw(self) -> Vec<u8> {
        self.data
    }

    fn index(&self, x: u32, y: u32) -> usize {
        (y as usize * self.width as usize + x as usize) * 3
    }

    /// The pixel at (x, y), which must lie inside.
    pub fn get_pixel(&self, x: u32, y: u32) -> Rgb {
        let i = self.index(x, y);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Set the pixel at (x, y), which must lie inside.
    pub fn put_pixel(&mut self, x: u32, y: u32, px: Rgb) {
        let i = self.index(x, y);
        self.data[i..i + 3].copy_from_slice(&px);
    }

    /// Every pixel in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Rgb> + '_ {
        self.data.chunks_exact(3).map(|p| [p[0], p[1], p[2]])
    }

    /// Copy `top` onto this picture with its top-left corner at (x, y), clipped.
    pub fn replace(&mut self, top: &Picture, x: i64, y: i64) {
        for ty in 0..top.height as i64 {
            let py = y + ty;
            if py < 0 || py >= self.height as i64 {
                continue;
            }
            let x0 = x.max(0);
            let x1 = (x + top.width as i64).min(self.width as i64);
            if x1 <= x0 {
                continue;
            }
            let src = top.index((x0 - x) as u32, ty as u32);
            let dst = self.index(x0 as u32, py as u32);
            let n = (x1 - x0) as usize * 3;
            self.data[dst..dst + n].copy_from_slice(&top.data[src..src + n]);
        }
    }
}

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

/// The map top-down for `glance map show --png`: the sensor's tiles, the
/// lights as the first phase of an episode shows them (N–S green), each with a
/// small arrow pointing the way of the traffic it governs; no agent.
pub fn render_map(map: &Map) -> Picture {
    let canvas = Canvas::new(map);
    let world = World::new(map.clone(), 0.0);
    let mut img = canvas.base().clone();
    canvas.draw_lights(&mut img, &world, &world.initial_state());
    let t = canvas.tile as i64;
    for (pos, _) in canvas.lights() {
        if let Some(hd) = light_heading(map, *pos) {
            let (x, y) = canvas.cell_xy(*pos);
            draw_arrow(
                &mut img,
                (x + t - t / 4, y + t - t / 4),
                hd,
                (t * 3 / 16).max(2),
                [250, 250, 250],
            );
        }
    }
    img
}

/// Side of a map cell in the top-down render, in pixels, on maps of at most
/// [`MAX_DRAWING_SIDE`] / 32 = 128 cells a side; larger maps are drawn with
/// smaller cells (see [`tile_for`]).
pub const FRAME_TILE: u32 = 32;

pub use crate::limits::{MAX_DRAWING_SIDE, MIN_FRAME_TILE};

/// The side of a cell, in pixels, of the drawing of a map of `width` ×
/// `height` cells: [`FRAME_TILE`], or less so that the drawing stays within
/// [`MAX_DRAWING_SIDE`] pixels a side, but never below [`MIN_FRAME_TILE`]
/// (a map of more than 512 cells a side is drawn larger; the commands that
/// draw refuse it, see `limits::drawing`).
pub fn tile_for(width: usize, height: usize) -> u32 {
    let side = width.max(height).max(1);
    let fit = (MAX_DRAWING_SIDE as usize / side).min(FRAME_TILE as usize) as u32;
    fit.max(MIN_FRAME_TILE)
}

/// The seed of the buildings' looks: the visual pipeline's, so that a building
/// looks the same in the top-down map as in the agent's field of view.
const STYLE_SEED: u64 = 0x5eed;

pub const FOV_COLOUR: Rgb = [40, 210, 255];
pub const ATTEND_COLOUR: Rgb = [255, 214, 0];
pub const AGENT_COLOUR: Rgb = [255, 120, 30];
pub const OUTLINE: Rgb = [20, 20, 24];
/// The other cars of a map with road users.
pub const CAR_COLOUR: Rgb = [60, 90, 235];
/// Pedestrians on crossings.
pub const PEDESTRIAN_COLOUR: Rgb = [235, 40, 160];

/// The whole map top-down at one moment: the lights in their current phases
/// (each lit as its governed approach sees it), the agent (cell and heading),
/// its six-cell field of view outlined and the attended cell highlighted.
pub fn render_frame(map: &Map, world: &World, ws: &WorldState, attended: Look) -> Picture {
    Canvas::new(map).frame(world, ws, attended)
}

/// The map drawn once with the visual sensor's tiles; each frame copies it and
/// adds what changes (lights, agent, field of view). Build one per replay.
pub struct Canvas {
    /// The side of a cell, in pixels ([`tile_for`] the map).
    tile: u32,
    base: Picture,
    /// Every light's cell with its tile lit red and lit green.
    lights: Vec<(glance_world::Pos, [Picture; 2])>,
}

impl Canvas {
    /// Render every cell of `map` with the visual sensor's tiles (noise-free).
    pub fn new(map: &Map) -> Canvas {
        let t = tile_for(map.width(), map.height());
        let mut base = Picture::new(map.width() as u32 * t, map.height() as u32 * t);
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
        let mut rendered = render_tiles(&tiles, t).into_iter();
        let mut next = || rendered.next().unwrap_or_else(|| Picture::new(t, t));
        let mut lights = Vec::new();
        for &pos in &cells {
            let tile = next();
            let (x, y) = cell_xy_at(pos, t);
            base.replace(&tile, x, y);
            if map.tile(pos) == Tile::Light {
                lights.push((pos, [tile, next()]));
            }
        }
        for &pos in &cells {
            if map.is_road(pos) {
                road_markings(&mut base, map, pos, t);
            }
        }
        Canvas {
            tile: t,
            base,
            lights,
        }
    }

    /// The side of a cell, in pixels.
    pub fn tile(&self) -> u32 {
        self.tile
    }

    /// The top-left pixel of a map cell.
    pub fn cell_xy(&self, pos: glance_world::Pos) -> (i64, i64) {
        cell_xy_at(pos, self.tile)
    }

    /// The pixels `[x0, x1) × [y0, y1)` of the six field-of-view cells of `pose`.
    pub fn fov_rect(&self, world: &World, pose: glance_world::PoseId) -> (i64, i64, i64, i64) {
        let fov = Location::ALL.map(|loc| world.cell_at(pose, loc));
        let rows = fov.iter().map(|p| p.0);
        let cols = fov.iter().map(|p| p.1);
        let (r0, r1) = (rows.clone().min().unwrap_or(0), rows.max().unwrap_or(0));
        let (c0, c1) = (cols.clone().min().unwrap_or(0), cols.max().unwrap_or(0));
        let t = self.tile as i64;
        (
            c0 as i64 * t,
            r0 as i64 * t,
            (c1 as i64 + 1) * t,
            (r1 as i64 + 1) * t,
        )
    }

    /// One frame: the lights as `ws` has them, the agent, its field of view
    /// and the `attended` cell.
    pub fn frame(&self, world: &World, ws: &WorldState, attended: Look) -> Picture {
        let mut img = self.base.clone();
        self.draw_lights(&mut img, world, ws);
        let (pos, heading) = world.pose(ws.pose);
        let t = self.tile as i64;
        let (x0, y0, x1, y1) = self.fov_rect(world, ws.pose);
        blend_rect(&mut img, x0, y0, x1, y1, FOV_COLOUR, 0.12);
        outline_rect(&mut img, x0, y0, x1, y1, (t / 16).max(1), FOV_COLOUR);
        for loc in attended.locations() {
            let (x, y) = self.cell_xy(world.cell_at(ws.pose, loc));
            blend_rect(&mut img, x, y, x + t, y + t, ATTEND_COLOUR, 0.30);
            outline_rect(
                &mut img,
                x - 1,
                y - 1,
                x + t + 1,
                y + t + 1,
                (t * 3 / 32).max(1),
                ATTEND_COLOUR,
            );
        }
        draw_road_users(&mut img, world, ws, t);
        draw_agent(&mut img, self.cell_xy(pos), heading, t);
        img
    }

    /// Draw every light lit as `ws` has it.
    fn draw_lights(&self, img: &mut Picture, world: &World, ws: &WorldState) {
        for (pos, lit) in &self.lights {
            let green = world.light_value_at(ws, *pos) == Some(SignValue::Green);
            let (x, y) = self.cell_xy(*pos);
            img.replace(&lit[green as usize], x, y);
        }
    }

    /// The map without lights lit as they change (each drawn red).
    pub fn base(&self) -> &Picture {
        &self.base
    }

    /// Every light's cell with its tile lit red and lit green.
    pub fn lights(&self) -> &[(glance_world::Pos, [Picture; 2])] {
        &self.lights
    }
}

/// The top-left pixel of a map cell whose side is `t` pixels.
fn cell_xy_at(pos: glance_world::Pos, t: u32) -> (i64, i64) {
    (pos.1 as i64 * t as i64, pos.0 as i64 * t as i64)
}

/// Render tiles with the sensor, six to a field-of-view image, noise-free.
fn render_tiles(tiles: &[(Content, u64)], t: u32) -> Vec<Picture> {
    let t = t as usize;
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
            let mut tile = Picture::new(t as u32, t as u32);
            for y in 0..t as u32 {
                for x in 0..t as u32 {
                    let px = img
                        .get(r.x0 + x as usize, r.y0 + y as usize)
                        .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
                    tile.put_pixel(x, y, px);
                }
            }
            out.push(tile);
        }
    }
    out
}

/// Dashed centre lines from a road cell toward each road neighbour, so that the
/// network reads at a glance.
fn road_markings(img: &mut Picture, map: &Map, pos: glance_world::Pos, t: u32) {
    let (x, y) = cell_xy_at(pos, t);
    let t = t as i64;
    let (cx, cy) = (x + t / 2, y + t / 2);
    let paint = [205, 200, 170];
    // At 32 pixels a cell: dashes of 4 pixels, 2 wide; a start square of 6.
    let (dash, w, start) = ((t / 8).max(1), (t / 32).max(1), (t * 3 / 32).max(1));
    for hd in Heading::ALL {
        let (dr, dc) = hd.forward();
        if !map.is_road((pos.0 + dr, pos.1 + dc)) {
            continue;
        }
        for k in 0..=t / 2 {
            if (k / dash) % 2 == 1 {
                continue;
            }
            let (px, py) = (cx + dc as i64 * k, cy + dr as i64 * k);
            fill_rect(img, px - w, py - w, px + w, py + w, paint);
        }
    }
    if map.starts().contains(&pos) {
        fill_rect(
            img,
            cx - start,
            cy - start,
            cx + start,
            cy + start,
            [120, 220, 210],
        );
    }
}

/// The other road users of `ws`: each car a smaller arrow-head along its
/// heading, shifted to the right of the cell's middle (its lane: oncoming cars
/// pass side by side), each pedestrian a square on its crossing.
fn draw_road_users(img: &mut Picture, world: &World, ws: &WorldState, t: i64) {
    for (pos, heading) in world.car_poses(ws) {
        let (x0, y0) = cell_xy_at(pos, t as u32);
        let (ry, rx) = heading.right();
        let shift = t / 6;
        draw_arrow(
            img,
            (
                x0 + t / 2 + rx as i64 * shift,
                y0 + t / 2 + ry as i64 * shift,
            ),
            heading,
            t * 3 / 10,
            CAR_COLOUR,
        );
    }
    for pos in world.pedestrian_cells(ws) {
        let (x0, y0) = cell_xy_at(pos, t as u32);
        let (a, b) = (t * 3 / 8, t * 5 / 8);
        fill_rect(img, x0 + a - 1, y0 + a - 1, x0 + b + 1, y0 + b + 1, OUTLINE);
        fill_rect(img, x0 + a, y0 + a, x0 + b, y0 + b, PEDESTRIAN_COLOUR);
    }
}

/// The agent: an arrow-head pointing along its heading, outlined.
fn draw_agent(img: &mut Picture, (x0, y0): (i64, i64), heading: Heading, t: i64) {
    draw_arrow(
        img,
        (x0 + t / 2, y0 + t / 2),
        heading,
        t * 2 / 5,
        AGENT_COLOUR,
    );
}

/// An outlined arrow-head centred on `(cx, cy)`: its tip `reach` pixels ahead
/// along `heading`, its base `reach` behind and 0.8 `reach` to either side.
fn draw_arrow(img: &mut Picture, (cx, cy): (i64, i64), heading: Heading, reach: i64, fill: Rgb) {
    let (fy, fx) = heading.forward();
    let (ry, rx) = heading.right();
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            // Along (u, forward positive) and across (v) the heading.
            let u = dy * fy as i64 + dx * fx as i64;
            let v = dy * ry as i64 + dx * rx as i64;
            let half = (reach - u) * 2 / 5;
            if u.abs() <= reach && v.abs() <= half {
                let edge = u.abs() >= reach - 1 || v.abs() >= half - 1;
                put(img, cx + dx, cy + dy, if edge { OUTLINE } else { fill });
            }
        }
    }
}

fn put(img: &mut Picture, x: i64, y: i64, px: Rgb) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, px);
    }
}

fn fill_rect(img: &mut Picture, x0: i64, y0: i64, x1: i64, y1: i64, px: Rgb) {
    for y in y0..y1 {
        for x in x0..x1 {
            put(img, x, y, px);
        }
    }
}

/// Mix `colour` into a rectangle with weight `a`.
fn blend_rect(img: &mut Picture, x0: i64, y0: i64, x1: i64, y1: i64, colour: Rgb, a: f32) {
    for y in y0.max(0)..y1.min(img.height() as i64) {
        for x in x0.max(0)..x1.min(img.width() as i64) {
            let mut p = img.get_pixel(x as u32, y as u32);
            for k in 0..3 {
                p[k] = (p[k] as f32 * (1.0 - a) + colour[k] as f32 * a + 0.5) as u8;
            }
            img.put_pixel(x as u32, y as u32, p);
        }
    }
}

/// A rectangle's border, `width` pixels inside `[x0, x1) × [y0, y1)`.
fn outline_rect(img: &mut Picture, x0: i64, y0: i64, x1: i64, y1: i64, width: i64, px: Rgb) {
    fill_rect(img, x0, y0, x1, y0 + width, px);
    fill_rect(img, x0, y1 - width, x1, y1, px);
    fill_rect(img, x0, y0, x0 + width, y1, px);
    fill_rect(img, x1 - width, y0, x1, y1, px);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in maps are small: drawn at the full tile.
    fn cell_xy(pos: glance_world::Pos) -> (i64, i64) {
        cell_xy_at(pos, FRAME_TILE)
    }

    #[test]
    fn cells_shrink_so_that_the_drawing_stays_within_its_side() {
        assert_eq!(tile_for(20, 12), FRAME_TILE);
        assert_eq!(tile_for(128, 128), FRAME_TILE);
        assert_eq!(tile_for(129, 3), 31);
        assert_eq!(tile_for(300, 10), 13);
        assert_eq!(tile_for(512, 512), MIN_FRAME_TILE);
        assert_eq!(tile_for(512, 512) * 512, MAX_DRAWING_SIDE);
        for side in 1..=512 {
            let t = tile_for(side, 1);
            assert!(
                t * side as u32 <= MAX_DRAWING_SIDE && t >= MIN_FRAME_TILE,
                "{side}"
            );
        }
        // Beyond 512 cells a side the smallest tile no longer fits: the drawing commands refuse.
        assert_eq!(tile_for(5, 52_000), MIN_FRAME_TILE);
    }

    fn world(name: &str) -> (Map, World) {
        let map = glance_world::builtin(name)
            .expect("built-in map")
            .expect("valid map");
        let world = World::new(map.clone(), 0.1);
        (map, world)
    }

    #[test]
    fn frame_draws_cars_and_pedestrians_where_they_are() {
        let (map, world) = world("e");
        // The world's stream of seed 5 (what the set-up's `stream(5, 1)` gives),
        // written out: the drawing module does not depend on the set-up.
        let mut rng = <rand_xoshiro::Xoshiro256PlusPlus as rand::SeedableRng>::seed_from_u64(
            5 ^ 0x9E37_79B9_7F4A_7C15,
        );
        let mut ws = world.reset(&mut rng);
        world.clear_road_users(&mut ws);
        world.place(&mut ws, world.pose_id((9, 1), Heading::N).unwrap());
        let count = |img: &Picture, c: Rgb| img.pixels().filter(|p| *p == c).count();
        let empty = render_frame(&map, &world, &ws, Look::NONE);
        assert_eq!(count(&empty, CAR_COLOUR), 0);
        assert_eq!(count(&empty, PEDESTRIAN_COLOUR), 0);
        let car = (1, 7);
        assert!(world.add_car(&mut ws, world.pose_id(car, Heading::E).unwrap()));
        assert!(world.add_pedestrian(&mut ws, (5, 4)));
        let full = render_frame(&map, &world, &ws, Look::NONE);
        let t = FRAME_TILE as i64;
        let inside = |img: &Picture, (r, c): glance_world::Pos, colour: Rgb| {
            let (x, y) = cell_xy((r, c));
            (x..x + t)
                .flat_map(|px| (y..y + t).map(move |py| (px, py)))
                .filter(|&(px, py)| img.get_pixel(px as u32, py as u32) == colour)
                .count()
        };
        assert!(inside(&full, car, CAR_COLOUR) > 10);
        assert_eq!(inside(&full, car, CAR_COLOUR), count(&full, CAR_COLOUR));
        assert!(inside(&full, (5, 4), PEDESTRIAN_COLOUR) > 10);
        assert_eq!(
            inside(&full, (5, 4), PEDESTRIAN_COLOUR),
            count(&full, PEDESTRIAN_COLOUR)
        );
    }

    #[test]
    fn frame_shows_agent_fov_attention_and_light_phase() {
        let (map, world) = world("c");
        let mut ws = world.initial_state();
        let plain = render_frame(&map, &world, &ws, Look::NONE);
        let t = FRAME_TILE;
        assert_eq!(
            plain.dimensions(),
            (map.width() as u32 * t, map.height() as u32 * t)
        );
        // Attending a cell changes that cell's pixels and no cell outside the FOV.
        let looked = render_frame(&map, &world, &ws, Look::of(Location::FR));
        let fr = world.cell_at(ws.pose, Location::FR);
        let changed = |a: &Picture, b: &Picture, pos: glance_world::Pos| {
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
        let flipped = render_frame(&map, &world, &ws, Look::NONE);
        assert!(changed(&plain, &flipped, light));
        // The agent's cell holds its colour.
        let (ax, ay) = cell_xy(world.pose(ws.pose).0);
        let c = t / 2;
        assert_eq!(plain.get_pixel(ax as u32 + c, ay as u32 + c), AGENT_COLOUR);
        // Deterministic.
        assert_eq!(
            plain,
            render_frame(&map, &world, &world.initial_state(), Look::NONE)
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
            let img = render_frame(&map, &world, &ws, Look::NONE);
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
            let px = |(x, y): (i64, i64)| img.get_pixel(x as u32, y as u32);
            assert!(
                px(behind) == AGENT_COLOUR && px(ahead) != AGENT_COLOUR,
                "heading {hd:?}: the arrow's wide base is behind, its narrow tip ahead"
            );
        }
    }
}
