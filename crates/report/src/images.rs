//! Pictures as files: the saliency model's maps and images, the top-down map
//! ([`glance_core::mapview::Picture`]) as PNG, and the saliency overlay (the
//! scene with its saliency and the numbered fixation path).

use std::path::Path;

use glance_core::mapview::Picture;
use glance_vision::saliency::{Fixation, SaliencyMap};
use glance_vision::{Image, Map};

use crate::{Context, Result};

/// Encode `bytes` (`w` × `h` pixels of `color`) as PNG into `path`, atomically.
fn save_png(
    path: &Path,
    bytes: &[u8],
    w: u32,
    h: u32,
    color: image::ExtendedColorType,
) -> Result<()> {
    use image::ImageEncoder as _;
    glance_lab::folder::write_with(path, |out| {
        image::codecs::png::PngEncoder::new(out)
            .write_image(bytes, w, h, color)
            .map_err(std::io::Error::other)
    })?;
    Ok(())
}

/// Encode an RGB picture as PNG into `path`, atomically (for drawings made in memory).
pub fn save_rgb_png(path: &Path, bytes: &[u8], w: u32, h: u32) -> Result<()> {
    save_png(path, bytes, w, h, image::ExtendedColorType::Rgb8)
}

/// Write a picture as PNG.
pub fn write_picture_png(img: &Picture, path: &Path) -> Result<()> {
    save_png(
        path,
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("{}: cannot write the PNG", path.display()))
}

/// A picture as an `image` buffer (for encoders).
pub fn rgb_image(img: &Picture) -> image::RgbImage {
    image::RgbImage::from_raw(img.width(), img.height(), img.as_raw().to_vec())
        .unwrap_or_else(|| image::RgbImage::new(img.width(), img.height()))
}

/// Write a map in [0, 1] as a grey PNG.
pub fn write_map_png(map: &Map, path: &Path) -> Result<()> {
    let bytes: Vec<u8> = map
        .data
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
        .collect();
    save_png(
        path,
        &bytes,
        map.width as u32,
        map.height as u32,
        image::ExtendedColorType::L8,
    )
    .with_context(|| format!("{}: cannot write the map", path.display()))
}

/// Write an RGB image as PNG.
pub fn write_image_png(img: &Image, path: &Path) -> Result<()> {
    save_png(
        path,
        &img.to_rgb8(),
        img.width as u32,
        img.height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("{}: cannot write the image", path.display()))
}

/// 3 × 5 bitmaps of the digits, one row per 3 bits.
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

fn draw_number(img: &mut Image, n: usize, x: i64, y: i64, px: i64, rgb: [f32; 3]) {
    let s = n.to_string();
    for (k, ch) in s.bytes().enumerate() {
        let d = DIGITS[(ch - b'0') as usize];
        let ox = x + k as i64 * 4 * px;
        img.fill_rect(ox - px, y - px, ox + 4 * px, y + 6 * px, [0.0; 3]);
        for (row, bits) in d.iter().enumerate() {
            for col in 0..3 {
                if bits >> (2 - col) & 1 == 1 {
                    let (x0, y0) = (ox + col as i64 * px, y + row as i64 * px);
                    img.fill_rect(x0, y0, x0 + px, y0 + px, rgb);
                }
            }
        }
    }
}

fn draw_line(img: &mut Image, a: (f32, f32), b: (f32, f32), w: i64, rgb: [f32; 3]) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) as usize).max(1);
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        img.fill_rect(
            x as i64 - w / 2,
            y as i64 - w / 2,
            x as i64 + w - w / 2,
            y as i64 + w - w / 2,
            rgb,
        );
    }
}

/// Where the saliency map starts to tint the scene, and how opaque its most
/// salient point is: below `HEAT_FLOOR` the scene shows untouched, so that a
/// reader sees what was looked at as well as where.
const HEAT_FLOOR: f32 = 0.15;
const HEAT_ALPHA: f32 = 0.6;

/// The scene in its own colours with the saliency map laid over it as a
/// red–yellow heat map whose opacity grows with saliency (none below
/// `HEAT_FLOOR`, `HEAT_ALPHA` at the peak), and the fixation path: thin
/// lines, an open ring at each fixation and its number beside it.
pub fn overlay(img: &Image, s: &SaliencyMap, fix: &[Fixation]) -> Image {
    let up = s.upsampled();
    let mut out = img.clone();
    for i in 0..out.r.len() {
        let v = up.data[i].clamp(0.0, 1.0);
        let a = HEAT_ALPHA * ((v - HEAT_FLOOR) / (1.0 - HEAT_FLOOR)).max(0.0);
        let heat = [1.0, v, 0.0];
        out.r[i] = img.r[i] * (1.0 - a) + heat[0] * a;
        out.g[i] = img.g[i] * (1.0 - a) + heat[1] * a;
        out.b[i] = img.b[i] * (1.0 - a) + heat[2] * a;
    }
    let px = ((img.width.max(img.height) / 250) as i64).max(1);
    let cyan = [0.2, 0.9, 1.0];
    let radius = 6.0 * px as f32;
    // The scan path runs from ring to ring, so that what is inside a ring
    // (the fixated spot) stays visible.
    for w in fix.windows(2) {
        let (dx, dy) = (w[1].x - w[0].x, w[1].y - w[0].y);
        let len = (dx * dx + dy * dy).sqrt();
        if len > 2.0 * radius {
            let (ux, uy) = (dx / len * radius, dy / len * radius);
            let (a, b) = ((w[0].x + ux, w[0].y + uy), (w[1].x - ux, w[1].y - uy));
            draw_line(&mut out, a, b, px, cyan);
        }
    }
    for (k, f) in fix.iter().enumerate() {
        // A dark rim under the ring keeps it visible on light and dark scenes.
        ring(&mut out, f.x, f.y, radius, 2.5 * px as f32, [0.0; 3]);
        ring(&mut out, f.x, f.y, radius, 1.2 * px as f32, cyan);
        // Up-right of the ring, kept inside the picture.
        let digits = (k + 1).to_string().len() as i64;
        let x = (f.x as i64 + 8 * px).min(img.width as i64 - (4 * digits + 1) * px);
        let y = (f.y as i64 - 8 * px).clamp(px, (img.height as i64 - 7 * px).max(px));
        draw_number(&mut out, k + 1, x.max(px), y, px, [1.0; 3]);
    }
    out
}

/// An open circle of radius `r` around (`cx`, `cy`), `w` pixels thick.
fn ring(img: &mut Image, cx: f32, cy: f32, r: f32, w: f32, rgb: [f32; 3]) {
    let outer = r + w / 2.0;
    let inner = (r - w / 2.0).max(0.0);
    let (x0, x1) = ((cx - outer).floor() as i64, (cx + outer).ceil() as i64);
    let (y0, y1) = ((cy - outer).floor() as i64, (cy + outer).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
            let d2 = dx * dx + dy * dy;
            if d2 <= outer * outer && d2 >= inner * inner {
                img.put(x, y, rgb);
            }
        }
    }
}
