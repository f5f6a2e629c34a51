//! The reports of the lab's experiments, one module each: the comparison
//! table first, then the figures, as a [`Document`] that `report.md`, the
//! terminal and the page render alike.

pub mod bottleneck;
pub mod emergence;
pub mod learners;
pub mod reproduce;
pub mod road_users;
pub mod search;
pub mod sweep;
pub mod transfer;
pub mod visual;

use std::path::Path;

use glance_lab::folder::write_file;

use crate::plot::{self, Panel};
use crate::render::{Document, Markdown, Renderer, Table};
use crate::{Result, error::draw_error};

/// `curves.png` and `curves.svg` of `panels`, then `report.md`: the title, the
/// introduction, the table and the curves.
pub fn write_reports(
    out: &Path,
    panels: &[Panel],
    curves_title: &str,
    title: &str,
    intro: &str,
    table: Table,
) -> Result<()> {
    plot::write_curves(
        &out.join("curves.png"),
        &out.join("curves.svg"),
        curves_title,
        panels,
    )
    .map_err(|e| draw_error(format!("{}: cannot draw the curves", out.display()), e))?;
    let mut doc = Document::new();
    doc.heading(1, title)
        .paragraph(intro)
        .table(table)
        .image("curves.png", "curves");
    write_file(out, "report.md", Markdown.render(&doc).as_bytes())?;
    Ok(())
}
