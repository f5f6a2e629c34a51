//! Learning curves as PNG and SVG (Fig. 4: average reward per episode, and its
//! 50-episode window average), drawn with plotters and an embedded font so that
//! no system font is needed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// One curve: a mean and, optionally, a band around it.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub mean: Vec<f64>,
    /// (low, high) per episode.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    pub color: RGBColor,
}

/// One panel: a title, a y-axis label, its curves.
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Colours for successive series.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Make the embedded font the one plotters calls "sans-serif" (once).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in; registering it cannot fail for a valid TTF.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

pub type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// A tick label with `decimals` decimals; a value that rounds to zero reads
/// `0`, never `-0` or `-0.00`.
pub fn tick_label(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

/// Decimals enough to tell apart ticks about a tenth of `range` apart.
pub fn tick_decimals(range: f64) -> usize {
    let step = range / 10.0;
    if !step.is_finite() || step <= 0.0 || step >= 1.0 {
        0
    } else {
        ((-step.log10()).ceil() as usize).min(6)
    }
}

/// An interval (mean ± half-width) kept at or above `floor`: a count's
/// interval never reaches below zero.
pub fn bounded(mean: f64, half: f64, floor: Option<f64>) -> (f64, f64) {
    let low = mean - half;
    (floor.map_or(low, |f| low.max(f)), mean + half)
}

/// A panel that draws itself into its area of a stacked figure.
pub trait Figure {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<()>
    where
        DB::ErrorType: 'static;
}

pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend of every chart here: boxed, 12-point labels, at `at`.
pub fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    at: SeriesLabelPosition,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

/// A key beside the data, not over it: split `area` into the plot (left) and
/// a column on the right holding one line and label per entry (a thin grey
/// line for a reference); returns the plot's part. The column is as wide as
/// the longest label needs, within [110, 260] pixels.
pub fn key_beside<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, RGBColor, bool)],
) -> DrawResult<DrawingArea<DB, Shift>>
where
    DB::ErrorType: 'static,
{
    if entries.is_empty() {
        return Ok(area.clone());
    }
    let longest = entries
        .iter()
        .map(|e| e.0.chars().count())
        .max()
        .unwrap_or(0);
    let width = (longest as i32 * 7 + 40).clamp(110, 260);
    let (w, _) = area.dim_in_pixel();
    let (plot, key) = area.split_horizontally(w as i32 - width);
    for (i, (label, color, reference)) in entries.iter().enumerate() {
        let y = 44 + 18 * i as i32;
        let style = if *reference {
            color.mix(0.5).stroke_width(1)
        } else {
            color.stroke_width(2)
        };
        key.draw(&PathElement::new(vec![(4, y), (22, y)], style))?;
        key.draw(&Text::new(
            label.to_string(),
            (28, y - 7),
            ("sans-serif", 12).into_font().color(&BLACK),
        ))?;
    }
    Ok(plot)
}

fn draw_stack<DB: DrawingBackend, F: Figure>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[F],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        panel.draw(area)?;
    }
    root.present()?;
    Ok(())
}

/// The size of a figure of `n` panels stacked.
fn figure_size(n: usize) -> (u32, u32) {
    (900, 300 * n as u32 + 40)
}

/// Draw `panels` stacked under `title`, as SVG text.
pub fn svg_string<F: Figure>(title: &str, panels: &[F]) -> DrawResult<String> {
    register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, figure_size(panels.len())).into_drawing_area();
        draw_stack(&root, title, panels)?;
    }
    Ok(out)
}

/// Draw `panels` stacked under `title`, into `png` and `svg`.
pub fn write_stack<F: Figure>(png: &Path, svg: &Path, title: &str, panels: &[F]) -> DrawResult<()> {
    register_font();
    let size = figure_size(panels.len());
    write_png_svg(
        png,
        svg,
        size,
        |root| draw_stack(&root, title, panels),
        |root| draw_stack(&root, title, panels),
    )
}

/// Draw a figure of `size` twice in memory, as PNG and as SVG, then write
/// each file atomically (a full disk leaves neither half written).
pub fn write_png_svg(
    png: &Path,
    svg: &Path,
    size: (u32, u32),
    draw_png: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult<()>,
    draw_svg: impl FnOnce(DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult<()>,
) -> DrawResult<()> {
    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw_png(root)?;
    }
    crate::images::save_rgb_png(png, &pixels, size.0, size.1)?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw_svg(root)?;
    }
    glance_lab::folder::write_with(svg, |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

impl Figure for Panel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<()>
    where
        DB::ErrorType: 'static,
    {
        let panel = self;
        let n = panel
            .series
            .iter()
            .map(|s| s.mean.len())
            .max()
            .unwrap_or(1)
            .max(2);
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for s in &panel.series {
            let mut vals: Vec<&f64> = s.mean.iter().collect();
            if let Some((l, h)) = &s.band {
                vals.extend(l.iter().chain(h.iter()));
            }
            for v in vals.into_iter().filter(|v| v.is_finite()) {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = ((hi - lo) * 0.05).max(1e-3);
        let entries: Vec<(&str, RGBColor, bool)> = panel
            .series
            .iter()
            .map(|s| (s.label.as_str(), s.color, false))
            .collect();
        let area = key_beside(area, &entries)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(52)
            .build_cartesian_2d(1f64..n as f64, (lo - pad)..(hi + pad))?;
        let y_decimals = tick_decimals(hi - lo + 2.0 * pad);
        chart
            .configure_mesh()
            .x_desc("episode")
            .x_label_formatter(&|x| tick_label(*x, 0))
            .y_label_formatter(&|y| tick_label(*y, y_decimals))
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 12))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for s in &panel.series {
            if let Some((l, h)) = &s.band {
                let upper = h.iter().enumerate().map(|(i, v)| (i as f64 + 1.0, *v));
                let lower = l
                    .iter()
                    .enumerate()
                    .rev()
                    .map(|(i, v)| (i as f64 + 1.0, *v));
                chart.draw_series(std::iter::once(Polygon::new(
                    upper.chain(lower).collect::<Vec<_>>(),
                    s.color.mix(0.2).filled(),
                )))?;
            }
            let pts = s.mean.iter().enumerate().map(|(i, v)| (i as f64 + 1.0, *v));
            chart.draw_series(LineSeries::new(pts, s.color.stroke_width(1)))?;
        }
        Ok(())
    }
}

/// Draw `panels` of curves stacked, into `png` and `svg`.
pub fn write_curves(png: &Path, svg: &Path, title: &str, panels: &[Panel]) -> DrawResult<()> {
    write_stack(png, svg, title, panels)
}

/// Points with intervals: (x, mean, half-width of the interval).
#[derive(Clone, Debug)]
pub struct PointSeries {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
    pub color: RGBColor,
}

/// A panel of points against a variable (k, a reward), with optional
/// horizontal reference lines (label, y).
#[derive(Clone, Debug)]
pub struct PointPanel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<PointSeries>,
    pub references: Vec<(String, f64)>,
    /// The least value the measure can take (`Some(0.0)` for counts):
    /// intervals and the axis stop there.
    pub floor: Option<f64>,
}

impl Figure for PointPanel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<()>
    where
        DB::ErrorType: 'static,
    {
        let panel = self;
        let pts = || panel.series.iter().flat_map(|s| s.points.iter());
        let finite = |v: &f64| v.is_finite();
        let xs: Vec<f64> = pts().map(|p| p.0).filter(finite).collect();
        let (x0, x1) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        let (x0, x1) = if x0.is_finite() { (x0, x1) } else { (0.0, 1.0) };
        let integer_x = xs.iter().all(|x| x.fract() == 0.0);
        let xpad = if integer_x {
            0.5
        } else {
            ((x1 - x0) * 0.06).max(1e-3)
        };
        let half = |p: &(f64, f64, f64)| if p.2.is_finite() { p.2 } else { 0.0 };
        let bar = |p: &(f64, f64, f64)| bounded(p.1, half(p), panel.floor);
        let ys: Vec<f64> = pts()
            .flat_map(|p| {
                let (low, high) = bar(p);
                [low, high]
            })
            .chain(panel.references.iter().map(|r| r.1))
            .filter(finite)
            .collect();
        let (y0, y1) = ys
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| {
                (lo.min(y), hi.max(y))
            });
        let (y0, y1) = if y0.is_finite() { (y0, y1) } else { (0.0, 1.0) };
        let ypad = ((y1 - y0) * 0.08).max(1e-3);
        // A count's axis starts at its floor, not below it.
        let y_low = match panel.floor {
            Some(f) if y0 >= f => f.max(y0 - ypad),
            _ => y0 - ypad,
        };
        let grey = RGBColor(0, 0, 0);
        let entries: Vec<(&str, RGBColor, bool)> = panel
            .references
            .iter()
            .map(|(label, _)| (label.as_str(), grey, true))
            .chain(
                panel
                    .series
                    .iter()
                    .map(|s| (s.label.as_str(), s.color, false)),
            )
            .collect();
        let area = key_beside(area, &entries)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 - xpad)..(x1 + xpad), y_low..(y1 + ypad))?;
        let x_fmt = |x: &f64| tick_label(*x, if integer_x { 0 } else { 2 });
        let y_decimals = tick_decimals(y1 + ypad - y_low);
        chart
            .configure_mesh()
            .x_desc(&panel.x_label)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&|y| tick_label(*y, y_decimals))
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 12))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (_, y) in &panel.references {
            chart.draw_series(LineSeries::new(
                [(x0 - xpad, *y), (x1 + xpad, *y)],
                BLACK.mix(0.5).stroke_width(1),
            ))?;
        }
        for s in &panel.series {
            let color = s.color;
            let means = s.points.iter().map(|p| (p.0, p.1));
            chart.draw_series(LineSeries::new(means, color.stroke_width(2)))?;
            chart.draw_series(s.points.iter().map(|p| {
                let (low, high) = bar(p);
                ErrorBar::new_vertical(p.0, low, p.1, high, color.filled(), 8)
            }))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The numbers after `key="` in every element of `svg` that has it.
    fn attr_values(svg: &str, key: &str) -> Vec<String> {
        svg.split(&format!("{key}=\""))
            .skip(1)
            .filter_map(|r| r.split('"').next())
            .map(str::to_string)
            .collect()
    }

    #[test]
    fn the_key_stands_beside_the_data_not_over_it() {
        let series = (0..5)
            .map(|i| Series {
                label: format!("arm-{i}"),
                mean: (0..50).map(|t| (t * (i + 1)) as f64).collect(),
                band: None,
                color: PALETTE[i],
            })
            .collect();
        let panel = Panel {
            title: "t".into(),
            y_label: "y".into(),
            series,
        };
        let svg = svg_string("key", &[panel]).unwrap();
        // The right-most point of any curve lies left of every label of the key.
        // (The curves have 50 points; the key's own strokes have two.)
        let right = attr_values(&svg, "points")
            .iter()
            .map(|pts| {
                pts.split_whitespace()
                    .filter_map(|p| p.split(',').next()?.parse::<f64>().ok())
                    .collect::<Vec<_>>()
            })
            .filter(|xs| xs.len() > 2)
            .flatten()
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(right > 400.0, "no curve found: {svg}");
        let labels: Vec<f64> = svg
            .split("<text")
            .skip(1)
            .filter(|t| t.contains("arm-"))
            .filter_map(|t| attr_values(t, "x").first()?.parse().ok())
            .collect();
        assert_eq!(labels.len(), 5, "{svg}");
        assert!(
            labels.iter().all(|&x| x > right),
            "a label of the key at x = {labels:?} is over the data, which reaches x = {right}"
        );
    }

    #[test]
    fn no_tick_label_reads_minus_zero() {
        for (v, d) in [(-0.0, 1), (-0.004, 2), (-0.4, 0), (-1e-9, 3)] {
            let label = tick_label(v, d);
            assert!(!label.starts_with('-'), "{v} → {label}");
        }
        assert_eq!(tick_label(-0.5, 1), "-0.5");
        assert_eq!(tick_label(-0.06, 1), "-0.1");
        assert_eq!(tick_decimals(0.5), 2);
        assert_eq!(tick_decimals(40.0), 0);
    }

    /// The numbers of every `<text>` element of an SVG.
    fn labels(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| t.split_once('>').and_then(|(_, r)| r.split_once("</text>")))
            .map(|(label, _)| label.trim().to_string())
            .collect()
    }

    #[test]
    fn a_count_panel_draws_no_interval_or_tick_below_zero() {
        let panel = PointPanel {
            title: "red lights".into(),
            x_label: "k".into(),
            y_label: "red lights".into(),
            series: vec![PointSeries {
                label: "per 100 episodes".into(),
                // Means near zero with intervals wider than the means.
                points: vec![(0.0, 387.0, 40.0), (1.0, 45.0, 102.0), (2.0, 0.0, 0.0)],
                color: PALETTE[0],
            }],
            references: vec![],
            floor: Some(0.0),
        };
        assert_eq!(bounded(45.0, 102.0, panel.floor), (0.0, 147.0));
        let svg = svg_string("t", std::slice::from_ref(&panel)).unwrap();
        let numbers: Vec<f64> = labels(&svg).iter().filter_map(|l| l.parse().ok()).collect();
        assert!(!numbers.is_empty(), "{svg}");
        assert!(numbers.iter().all(|&n| n >= 0.0), "{numbers:?}");
        for l in labels(&svg) {
            assert!(!l.starts_with("-0"), "{l}");
        }
        // Without the floor, the same panel's axis would reach below zero.
        let free = PointPanel {
            floor: None,
            ..panel
        };
        let svg = svg_string("t", &[free]).unwrap();
        let numbers: Vec<f64> = labels(&svg).iter().filter_map(|l| l.parse().ok()).collect();
        assert!(numbers.iter().any(|&n| n < 0.0), "{numbers:?}");
    }

    #[test]
    fn curve_panels_label_zero_as_zero() {
        let panel = Panel {
            title: "t".into(),
            y_label: "avg reward".into(),
            series: vec![Series {
                label: "x".into(),
                mean: (0..50).map(|i| -0.05 + 0.002 * i as f64).collect(),
                band: None,
                color: PALETTE[0],
            }],
        };
        let svg = svg_string("t", &[panel]).unwrap();
        for l in labels(&svg) {
            assert!(!(l.starts_with("-0") && l.parse::<f64>() == Ok(0.0)), "{l}");
            assert_ne!(l, "-0");
        }
    }
}
