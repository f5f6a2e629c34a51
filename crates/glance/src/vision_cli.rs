//! The image side of the command line: reading a user's image, writing maps
//! and overlays, and the search-array experiment. Errors name the file.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use glance_vision::image::MAX_PIXELS;
use glance_vision::saliency::{Fixation, SaliencyMap};
use glance_vision::search::{SearchReport, search_report};
use glance_vision::{Image, Map};

/// The largest image file read, in bytes.
pub const MAX_IMAGE_BYTES: u64 = 512 << 20;

/// Read a PNG or JPEG file into the model's image type.
pub fn load_image(path: &Path) -> Result<Image> {
    let name = path.display().to_string();
    let size = std::fs::metadata(path)
        .with_context(|| format!("{name}: cannot open the image"))?
        .len();
    if size > MAX_IMAGE_BYTES {
        bail!(
            "{name}: the file is {size} bytes, more than the {MAX_IMAGE_BYTES} an image may have"
        );
    }
    let bytes = std::fs::read(path).with_context(|| format!("{name}: cannot read the image"))?;
    decode_image(&name, &bytes, MAX_PIXELS)
}

/// Decode PNG or JPEG bytes into the model's image type, refusing images of
/// more than `max_pixels`; `name` names the image in every error.
pub fn decode_image(name: &str, bytes: &[u8], max_pixels: usize) -> Result<Image> {
    let reader = || {
        image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .with_context(|| format!("{name}: cannot read the image"))
    };
    let (w, h) = reader()?
        .into_dimensions()
        .map_err(|e| anyhow!("{name}: not a readable PNG or JPEG image: {e}"))?;
    let (w, h) = (w as usize, h as usize);
    if w.saturating_mul(h) > max_pixels {
        bail!(
            "{name}: the image is {w}×{h}, more than the {max_pixels} pixels the saliency model accepts; scale it down first"
        );
    }
    let decoded = reader()?
        .decode()
        .map_err(|e| anyhow!("{name}: cannot decode the image (truncated or corrupt?): {e}"))?;
    let rgb = decoded.to_rgb8();
    Image::from_rgb8(w, h, rgb.as_raw()).map_err(|e| anyhow!("{name}: {e}"))
}

/// Write a map in [0, 1] as a grey PNG.
pub fn write_map_png(map: &Map, path: &Path) -> Result<()> {
    let bytes: Vec<u8> = map
        .data
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
        .collect();
    image::save_buffer(
        path,
        &bytes,
        map.width as u32,
        map.height as u32,
        image::ColorType::L8,
    )
    .with_context(|| format!("{}: cannot write the map", path.display()))
}

/// Write an RGB image as PNG.
pub fn write_image_png(img: &Image, path: &Path) -> Result<()> {
    image::save_buffer(
        path,
        &img.to_rgb8(),
        img.width as u32,
        img.height as u32,
        image::ColorType::Rgb8,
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

/// The image dimmed, the saliency map laid over it in red–yellow, and the
/// numbered fixation path.
pub fn overlay(img: &Image, s: &SaliencyMap, fix: &[Fixation]) -> Image {
    let up = s.upsampled();
    let mut out = img.clone();
    for i in 0..out.r.len() {
        let v = up.data[i];
        let grey = 0.5 * (img.r[i] + img.g[i] + img.b[i]) / 3.0;
        out.r[i] = grey * (1.0 - v) + v;
        out.g[i] = grey * (1.0 - v) + v * v;
        out.b[i] = grey * (1.0 - v);
    }
    let px = ((img.width.max(img.height) / 250) as i64).max(1);
    for w in fix.windows(2) {
        draw_line(
            &mut out,
            (w[0].x, w[0].y),
            (w[1].x, w[1].y),
            px,
            [0.2, 0.9, 1.0],
        );
    }
    for (k, f) in fix.iter().enumerate() {
        glance_vision::render::disc(&mut out, f.x, f.y, 2.5 * px as f32, [0.2, 0.9, 1.0]);
        draw_number(
            &mut out,
            k + 1,
            f.x as i64 + 3 * px,
            f.y as i64 - 6 * px,
            px,
            [1.0; 3],
        );
    }
    out
}

/// The Markdown image of the plot [`SearchResult::write`] draws.
pub const SLOPES_IMAGE: &str = "![fixations to the target against N](search-slopes.png)";

/// The search experiment's result (pop-out rates and slopes with their
/// intervals, computed in `glance_vision::search`), with its files and plot.
#[derive(Clone, Debug)]
pub struct SearchResult(pub SearchReport);

impl std::ops::Deref for SearchResult {
    type Target = SearchReport;
    fn deref(&self) -> &SearchReport {
        &self.0
    }
}

/// Run the search-array experiment: `trials` displays per target kind and set size.
pub fn search_arrays(trials: usize, seed: u64) -> Result<SearchResult> {
    Ok(SearchResult(search_report(trials, seed)?))
}

impl SearchResult {
    /// Write `search.csv`, `search.md` and the plot `search-slopes.png`/`.svg` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::output::write_file(dir, "search.csv", self.csv().as_bytes())?;
        let md = format!("{}\n{SLOPES_IMAGE}\n", self.markdown());
        crate::output::write_file(dir, "search.md", md.as_bytes())?;
        self.plot(
            &dir.join("search-slopes.png"),
            &dir.join("search-slopes.svg"),
        )
        .map_err(|e| anyhow!("{}: cannot draw the search slopes: {e}", dir.display()))
    }

    /// Fixations to the target against the set size, one line per target
    /// kind with the 95% band of its means, and each kind's first-fixation
    /// rate and slope with their intervals in the legend: flat for feature
    /// targets, rising for the conjunction.
    fn plot(&self, png: &Path, svg: &Path) -> crate::plot::DrawResult<()> {
        use plotters::prelude::*;
        fn draw<DB: DrawingBackend>(
            r: &SearchResult,
            root: DrawingArea<DB, plotters::coord::Shift>,
        ) -> crate::plot::DrawResult<()>
        where
            DB::ErrorType: 'static,
        {
            root.fill(&WHITE)?;
            let x_max = r.set_sizes.iter().copied().max().unwrap_or(1) as f64;
            let y_max = r
                .rows
                .iter()
                .flat_map(|row| row.mean_ci.iter().map(|c| c.1))
                .fold(2.0f64, f64::max);
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "Search: fixations to the target ({} displays per point, 95% intervals)",
                        r.trials
                    ),
                    ("sans-serif", 18),
                )
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(48)
                .build_cartesian_2d(0.0..x_max + 2.0, 0.0..y_max * 1.05)?;
            chart
                .configure_mesh()
                .x_desc("items (set size)")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_desc("fixations to the target")
                .y_label_formatter(&|y| format!("{y:.0}"))
                .label_style(("sans-serif", 12))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            for (i, row) in r.rows.iter().enumerate() {
                let color = crate::plot::PALETTE[i % crate::plot::PALETTE.len()];
                let xs: Vec<f64> = r.set_sizes.iter().map(|&n| n as f64).collect();
                let ci = xs.iter().zip(&row.mean_ci);
                let band: Vec<(f64, f64)> = ci
                    .clone()
                    .map(|(&x, c)| (x, c.1))
                    .chain(ci.rev().map(|(&x, c)| (x, c.0.max(0.0))))
                    .collect();
                chart.draw_series(std::iter::once(Polygon::new(
                    band,
                    color.mix(0.15).filled(),
                )))?;
                let pts: Vec<(f64, f64)> =
                    xs.iter().copied().zip(row.mean.iter().copied()).collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                    .label(format!(
                        "{}: first fixation {:.1}% [{:.1}, {:.1}], slope {:.3} [{:.3}, {:.3}]",
                        row.kind.name(),
                        100.0 * row.rate,
                        100.0 * row.rate_ci.0,
                        100.0 * row.rate_ci.1,
                        row.slope,
                        row.slope_ci.0,
                        row.slope_ci.1
                    ))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
            }
            crate::plot::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
            root.present()?;
            Ok(())
        }
        crate::plot::register_font();
        draw(
            self,
            BitMapBackend::new(png, (800, 480)).into_drawing_area(),
        )?;
        draw(self, SVGBackend::new(svg, (800, 480)).into_drawing_area())?;
        Ok(())
    }
}
