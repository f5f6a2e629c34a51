//! The report of the search arrays: the table of pop-out rates, fixations and
//! slopes with their intervals, and the plot of fixations to the target
//! against the set size.

use std::path::Path;

use glance_lab::folder::write_file;
use glance_lab::search::SearchResult;

use crate::{Result, error::draw_error};

/// The Markdown image of the plot [`write()`] draws.
pub const SLOPES_IMAGE: &str = "![fixations to the target against N](search-slopes.png)";

/// The Markdown table (written by the vision crate with the statistics it computes).
pub fn markdown(r: &SearchResult) -> String {
    r.0.markdown()
}

/// Write `search.md` and the plot `search-slopes.png`/`.svg` into `dir`.
pub fn write(r: &SearchResult, dir: &Path) -> Result<()> {
    let md = format!("{}\n{SLOPES_IMAGE}\n", markdown(r));
    write_file(dir, "search.md", md.as_bytes())?;
    plot_slopes(
        r,
        &dir.join("search-slopes.png"),
        &dir.join("search-slopes.svg"),
    )
    .map_err(|e| {
        draw_error(
            format!("{}: cannot draw the search slopes", dir.display()),
            e,
        )
    })
}

/// Fixations to the target against the set size, one line per target
/// kind with the 95% band of its means, and each kind's first-fixation
/// rate and slope with their intervals in the legend: flat for feature
/// targets, rising for the conjunction.
fn plot_slopes(r: &SearchResult, png: &Path, svg: &Path) -> crate::plot::DrawResult<()> {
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
            let pts: Vec<(f64, f64)> = xs.iter().copied().zip(row.mean.iter().copied()).collect();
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
    crate::plot::write_png_svg(
        png,
        svg,
        (800, 480),
        |root| draw(r, root),
        |root| draw(r, root),
    )
}
