//! Every count a user gives, bounded before anything is allocated: one table
//! (docs/limits.md lists the same), and one check that names the flag or key
//! and the limit. The limits are chosen so that the largest accepted value
//! fits in a few GiB with margin; where streaming removes the need for a
//! limit (metrics written per episode, images drawn frame by frame), there is none.

/// Learning episodes of a run (`episodes`, `--episodes`): the per-episode
/// metrics held in memory take about 60 bytes each (600 MB at the limit).
pub const MAX_EPISODES: usize = 10_000_000;
/// Greedy evaluation episodes of a run (`eval_episodes`).
pub const MAX_EVAL_EPISODES: usize = 10_000_000;
/// Steps of the one episode a replay or a report draws: each step is a frame.
pub const MAX_REPLAY_STEPS: usize = 10_000;
/// Seeds per arm of an experiment (`--seeds`, `--visual-seeds`, a sweep's `seeds`).
pub const MAX_SEEDS: usize = 10_000;
/// Runs of one experiment or sweep (arms × seeds).
pub const MAX_RUNS: usize = 20_000;
/// Fixations of the saliency model (`--fixations`, Python `fixations`).
pub const MAX_FIXATIONS: usize = 10_000;
/// Displays per set size of the search arrays (`--trials`).
pub const MAX_TRIALS: usize = 10_000;
/// Greedy episodes observed by `glance aliasing --episodes`.
pub const MAX_ALIASING_EPISODES: usize = 100_000;
/// Steps of greedy episodes recorded at once (aliasing: episodes × episode_steps);
/// a recorded step takes about 200 bytes.
pub const MAX_RECORDED_STEPS: usize = 5_000_000;
/// Environments of one vectorised Python environment (`num_envs`).
pub const MAX_ENVS: usize = 65_536;
/// Seeds are 0 ≤ seed < 2⁶³ (TOML integers are 64-bit signed).
pub const SEED_LIMIT: u64 = 1 << 63;

/// The memory the recorded greedy episodes of one replay or report may take
/// (every step's world state is kept to draw it).
pub const MAX_RECORDED_BYTES: u64 = 1 << 30;

/// The memory an episode of `steps` steps takes recorded for drawing, each
/// world state `state_bytes` bytes (held twice: the episode and its frames).
pub fn recorded_bytes(steps: usize, state_bytes: usize) -> u64 {
    let per_step = state_bytes as u64 + 64;
    (steps as u64 + 1)
        .saturating_mul(per_step)
        .saturating_mul(2)
}

/// The smallest side of a drawn cell, in pixels (the visual sensor's smallest tile).
pub const MIN_FRAME_TILE: u32 = 8;

/// The longest side of a drawing of the map (`map show --png`, a replay's
/// frames, the report's maps), in pixels: 4096 × 4096 RGB is 48 MiB a frame.
pub const MAX_DRAWING_SIDE: u32 = 4096;

/// Refuse to draw an episode of `steps` steps on a map of `width` × `height`
/// cells whose world state takes `state_bytes` bytes (0 for a map drawn
/// alone): more than [`MAX_REPLAY_STEPS`] steps, a map with more than 512
/// cells on a side (a drawing is at most [`MAX_DRAWING_SIDE`] pixels a side,
/// at least [`MIN_FRAME_TILE`] a cell; larger maps are drawn with smaller
/// cells, see `mapview::tile_for`), or a recorded episode larger than
/// [`MAX_RECORDED_BYTES`]. The frames themselves are drawn one at a time.
pub fn drawing(
    steps: usize,
    width: usize,
    height: usize,
    state_bytes: usize,
) -> Result<(), LimitError> {
    if steps > MAX_REPLAY_STEPS {
        return Err(LimitError(format!(
            "episode_steps = {steps}: more than the {MAX_REPLAY_STEPS} steps a replay draws (one frame a step; see docs/limits.md)"
        )));
    }
    let cells = (MAX_DRAWING_SIDE / MIN_FRAME_TILE) as usize;
    if width.max(height) > cells {
        return Err(LimitError(format!(
            "the map is {width} × {height} cells: glance draws maps of at most {cells} cells a side ({MAX_DRAWING_SIDE} pixels at {MIN_FRAME_TILE} a cell; see docs/limits.md)"
        )));
    }
    let bytes = recorded_bytes(steps, state_bytes);
    if bytes > MAX_RECORDED_BYTES {
        return Err(LimitError(format!(
            "an episode of {steps} steps on this {width} × {height} map takes {} MiB recorded ({state_bytes} bytes a step), more than the {} MiB a replay holds; replay shorter episodes (episode_steps; see docs/limits.md)",
            bytes >> 20,
            MAX_RECORDED_BYTES >> 20
        )));
    }
    Ok(())
}

/// A count above its limit (or below 1), naming the flag or key.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct LimitError(pub String);

/// Refuse `n` of `name` (a flag or key) outside `1..=max`.
pub fn count(name: &str, n: usize, max: usize) -> Result<(), LimitError> {
    if n == 0 {
        return Err(LimitError(format!("{name} 0: give at least 1")));
    }
    at_most(name, n, max)
}

/// Refuse `n` of `name` (a flag or key) above `max`.
pub fn at_most(name: &str, n: usize, max: usize) -> Result<(), LimitError> {
    if n > max {
        return Err(LimitError(format!(
            "{name} {n}: more than the {max} glance accepts (see docs/limits.md)"
        )));
    }
    Ok(())
}

/// Refuse a seed of `name` outside 0 ≤ seed < 2⁶³.
pub fn seed(name: &str, seed: u64) -> Result<(), LimitError> {
    if seed >= SEED_LIMIT {
        return Err(LimitError(format!(
            "{name} {seed}: seeds are 0 ≤ seed < 2^63 ({SEED_LIMIT})"
        )));
    }
    Ok(())
}

/// Refuse `seeds` seeds from `first` whose last one would reach 2⁶³.
pub fn seed_range(name: &str, first: u64, seeds: usize) -> Result<(), LimitError> {
    seed(name, first)?;
    let last = first.checked_add(seeds.saturating_sub(1) as u64);
    if last.is_none_or(|l| l >= SEED_LIMIT) {
        return Err(LimitError(format!(
            "{name} {first} with {seeds} seeds: the last seed would reach 2^63; seeds are 0 ≤ seed < 2^63 ({SEED_LIMIT})"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_seeds_are_refused_naming_the_flag_and_the_limit() {
        assert!(count("--seeds", 10, MAX_SEEDS).is_ok());
        let e = count("--seeds", 1_000_000, MAX_SEEDS).unwrap_err().0;
        assert!(e.contains("--seeds 1000000") && e.contains("10000"), "{e}");
        assert!(count("--trials", 0, MAX_TRIALS).is_err());
        assert!(seed("--seed", (1 << 63) - 1).is_ok());
        let e = seed("--seed", 1 << 63).unwrap_err().0;
        assert!(e.contains("0 ≤ seed < 2^63"), "{e}");
        assert!(seed_range("--seed", (1 << 63) - 2, 2).is_ok());
        assert!(seed_range("--seed", (1 << 63) - 2, 3).is_err());
        assert!(drawing(100, 20, 20, 100).is_ok());
        assert!(
            drawing(20_000, 5, 5, 100)
                .unwrap_err()
                .0
                .contains("10000 steps")
        );
        // The largest map is drawn (with smaller cells); a longer side is refused.
        assert!(drawing(MAX_REPLAY_STEPS, 512, 512, 1000).is_ok());
        let e = drawing(0, 5, 52_000, 0).unwrap_err().0;
        assert!(
            e.contains("5 × 52000") && e.contains("512 cells a side"),
            "{e}"
        );
        let e = drawing(10_000, 512, 512, 300_000).unwrap_err().0;
        assert!(
            e.contains("300000 bytes a step") && e.contains("1024 MiB"),
            "{e}"
        );
    }
}
