//! The report of `glance experiment transfer`: the measures of the last map's
//! curve, transferred against from scratch, and both curves.

use glance_core::trainer::RunResult;
use glance_lab::stats::{Band, MA_WINDOW, curve, moving_average};
use glance_lab::transfer::Transfer;

use super::{reproduce::band_series, write_reports};
use crate::Result;
use crate::plot::Panel;
use crate::render::{Document, Renderer, Table, Terminal};

/// The measures: transferred, from scratch, their paired difference.
pub fn table(t: &Transfer) -> Table {
    let mut table = Table::new([
        "measure",
        "transferred",
        "from scratch",
        "difference (paired)",
    ]);
    for (name, a, b, d) in t.measures() {
        table.row([
            name.to_string(),
            a.to_string(),
            b.to_string(),
            d.to_string(),
        ]);
    }
    table
}

/// The table for the terminal.
pub fn terminal(t: &Transfer) -> String {
    let mut doc = Document::new();
    doc.table(table(t));
    Terminal::default().render(&doc)
}

/// Draw the curves and write `report.md` (the lab wrote `transfer.csv`).
pub fn write(t: &Transfer) -> Result<()> {
    let out = &t.options.out;
    let band = |runs: Vec<&RunResult>| {
        let curves: Vec<Vec<f64>> = runs
            .iter()
            .map(|r| moving_average(&curve(r), MA_WINDOW))
            .collect();
        Band::of(&curves)
    };
    let last = t.maps.last().cloned().unwrap_or_default();
    let transferred = band(t.chains.iter().filter_map(|c| c.last()).collect());
    let scratch = band(t.scratch.iter().collect());
    let panels = vec![Panel {
        title: format!("map {last}: {MA_WINDOW}-episode average reward, mean ± 1 s.d. over seeds"),
        y_label: "avg reward".into(),
        series: vec![
            band_series(
                &format!("after {}", t.maps[..t.maps.len() - 1].join(", ")),
                &transferred,
                0,
            ),
            band_series("from scratch", &scratch, 1),
        ],
    }];
    let title = format!("transfer {} vs {last} from scratch", t.maps.join(" → "));
    let intro = format!(
        "Learn on {} in turn, carrying the Q-table from map to map, against learning on {last} from scratch; {} seeds, {} episodes a map, {} critic, {} learner. Measures on the last map's curve of average reward per step; ± is a 95% confidence interval over seeds (Student's t); the difference is paired by seed.",
        t.maps.join(" → "),
        t.options.seeds,
        t.options.base.episodes,
        t.options.base.critic.name(),
        t.options.base.learner.name()
    );
    write_reports(
        out,
        &panels,
        &title,
        "glance experiment transfer",
        &intro,
        table(t),
    )
}
