//! Search arrays: fixations of the unbiased saliency model until it lands
//! on the target, on displays drawn from a class (set sizes, jitter, shapes,
//! contrasts, noise; `glance_vision::search`), per target kind: pop-out rates
//! and slopes with their 95% intervals.

use std::path::Path;

use glance_vision::search::{SearchReport, search_report};

use crate::Result;
use crate::folder::write_file;

/// The search experiment's result (pop-out rates and slopes with their
/// intervals, computed in `glance_vision::search`).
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
    /// Write `search.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_file(dir, "search.csv", self.csv().as_bytes())?;
        Ok(())
    }
}
