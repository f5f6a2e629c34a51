//! Drawing a map for a person: in the terminal (with colour on a TTY) and as a PNG.

use std::path::Path;

use anyhow::{Context, Result};
use glance_world::{Heading, Map, Tile};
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
