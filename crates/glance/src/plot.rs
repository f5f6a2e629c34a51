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
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub(crate) fn register_font() {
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

pub(crate) type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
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
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(52)
            .build_cartesian_2d(1f64..n as f64, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("episode")
            .x_label_formatter(&|x| format!("{x:.0}"))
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
            let color = s.color;
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(1)))?
                .label(&s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    root.present()?;
    Ok(())
}

/// The legend of every chart here: boxed, 12-point labels, at `position`.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    position: SeriesLabelPosition,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

/// Draw `panels` stacked, into `png` and `svg`.
pub fn write_curves(png: &Path, svg: &Path, title: &str, panels: &[Panel]) -> DrawResult<()> {
    register_font();
    let size = (900, 300 * panels.len() as u32 + 40);
    {
        let root = BitMapBackend::new(png, size).into_drawing_area();
        draw(&root, title, panels)?;
    }
    {
        let root = SVGBackend::new(svg, size).into_drawing_area();
        draw(&root, title, panels)?;
    }
    Ok(())
}

/// The trailing moving average over `window` (over those available at the start).
pub fn moving_average(xs: &[f64], window: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(xs.len());
    let mut sum = 0.0;
    for i in 0..xs.len() {
        sum += xs[i];
        if i >= window {
            sum -= xs[i - window];
        }
        out.push(sum / (i + 1).min(window) as f64);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_uses_what_is_available_before_the_window_fills() {
        let ma = moving_average(&[1.0, 3.0, 5.0, 7.0], 2);
        assert_eq!(ma, vec![1.0, 2.0, 4.0, 6.0]);
    }
}
