//! Long work shows progress, and stops cleanly: progress bars on a terminal,
//! and the flag that Ctrl-C or SIGTERM sets so that runs stop at the end of
//! their current episode (a second Ctrl-C stops at once). Before a run's
//! episodes start (and in every command that runs none: map check,
//! search-array, reading a configuration from a FIFO, …) the first signal
//! stops at once: there is nothing to checkpoint.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{ProgressBar, ProgressStyle};

/// Set by Ctrl-C or SIGTERM: runs stop at the end of their current episode.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Set once episodes run (by [`bar`]): from then on the first signal stops
/// at the end of the current episode, with a checkpoint.
static EPISODES_RUN: AtomicBool = AtomicBool::new(false);

/// The exit code of a run stopped by a signal (128 + SIGINT).
pub const INTERRUPTED: u8 = 130;

/// Make the first Ctrl-C (or SIGTERM) set [`STOP`], the second exit at once.
pub fn install_interrupt_handler() {
    let result = ctrlc::set_handler(|| {
        if !EPISODES_RUN.load(Ordering::SeqCst) {
            eprintln!("\nstopped");
            std::process::exit(INTERRUPTED as i32);
        }
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\nstopping now, without a checkpoint");
            std::process::exit(INTERRUPTED as i32);
        }
        eprintln!(
            "\nstopping at the end of the current episode (press Ctrl-C again to stop at once)"
        );
    });
    if let Err(e) = result {
        eprintln!("warning: Ctrl-C will stop at once, without a checkpoint: {e}");
    }
}

/// A bar counting `total` episodes, hidden when `quiet` or not on a terminal.
/// Made when episodes start: from then on, the first signal stops them at the
/// end of the current episode.
pub fn bar(total: u64, quiet: bool, what: &str) -> ProgressBar {
    EPISODES_RUN.store(true, Ordering::SeqCst);
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} episodes ({eta} left)")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    pb.set_style(style);
    pb.set_message(what.to_string());
    pb
}
