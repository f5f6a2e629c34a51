//! Search arrays: fixations of the unbiased saliency model until it lands
//! on the target, against the number of distractors, per target kind
//! (pop-out for colour, orientation and luminance, serial for the conjunction).

use std::path::Path;

use glance_vision::search::{SearchKind, fixation_counts, slope};

use crate::Result;
use crate::folder::write_file;

/// One target kind of the search experiment.
#[derive(Clone, Debug)]
pub struct SearchRow {
    pub kind: SearchKind,
    /// Mean fixations to the target at each set size.
    pub mean: Vec<f64>,
    /// Their standard deviation over the displays.
    pub sd: Vec<f64>,
    /// Least-squares slope of the means against N, in fixations per distractor.
    pub slope: f64,
}

/// Mean fixations to the target per kind and set size, with the slopes.
#[derive(Clone, Debug)]
pub struct SearchResult {
    /// The set sizes N (distractors).
    pub ns: Vec<usize>,
    pub rows: Vec<SearchRow>,
    /// Displays per (kind, N).
    pub trials: usize,
}

/// Run the search-array experiment, the (kind, N) cells on all cores.
pub fn search_arrays(trials: usize, seed: u64) -> SearchResult {
    use rayon::prelude::*;
    let ns = vec![4, 8, 16, 24, 32, 40];
    let xs: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
    let cells: Vec<(SearchKind, usize)> = SearchKind::ALL
        .iter()
        .flat_map(|&k| ns.iter().map(move |&n| (k, n)))
        .collect();
    let stats: Vec<(f64, f64)> = cells
        .par_iter()
        .map(|&(k, n)| {
            let c = fixation_counts(k, n, trials, seed);
            let len = c.len().max(1) as f64;
            let mean = c.iter().sum::<usize>() as f64 / len;
            let var = c.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / len;
            (mean, var.sqrt())
        })
        .collect();
    let rows = SearchKind::ALL
        .iter()
        .zip(stats.chunks(ns.len()))
        .map(|(&kind, st)| {
            let mean: Vec<f64> = st.iter().map(|s| s.0).collect();
            SearchRow {
                kind,
                slope: slope(&xs, &mean),
                sd: st.iter().map(|s| s.1).collect(),
                mean,
            }
        })
        .collect();
    SearchResult { ns, rows, trials }
}

impl SearchResult {
    /// CSV: kind, N, mean and s.d. of the fixations, displays.
    pub fn csv(&self) -> String {
        let mut s = String::from("target,distractors,mean_fixations,sd_fixations,displays\n");
        for r in &self.rows {
            for ((n, m), sd) in self.ns.iter().zip(&r.mean).zip(&r.sd) {
                s.push_str(&format!("{},{n},{m},{sd},{}\n", r.kind.name(), self.trials));
            }
        }
        s
    }

    /// Write `search.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_file(dir, "search.csv", self.csv().as_bytes())?;
        Ok(())
    }
}
