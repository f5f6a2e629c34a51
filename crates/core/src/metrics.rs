//! What episodes did: the per-episode metrics of SPEC §6 and the greedy evaluation.

use glance_world::Attention;
use serde::{Deserialize, Serialize};

/// What happened in one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Sum of rewards.
    pub total_reward: f64,
    /// Steps taken.
    pub steps: u32,
    /// Illegal moves.
    pub off_road: u32,
    /// Moves that ran a red light.
    pub red_lights: u32,
    /// Moves that entered a signalised intersection (through red or green).
    pub signal_entries: u32,
    /// How often each location was attended, in the order `FL FF FR L F R`, and
    /// how often nothing was (`N`, last).
    pub attention: [u32; Attention::COUNT],
}

impl EpisodeMetrics {
    /// Average reward per step (Fig. 4, top row).
    pub fn avg_reward(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.total_reward / self.steps as f64
        }
    }
}

/// The greedy policy's behaviour after learning (SPEC §6).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation {
    /// Evaluation episodes run.
    pub episodes: usize,
    /// Mean over episodes of the average reward per step.
    pub avg_reward: f64,
    /// Off-road moves in all evaluation episodes.
    pub off_road: u64,
    /// Red-light violations in all evaluation episodes.
    pub red_lights: u64,
    /// Entries into signalised intersections in all evaluation episodes: how
    /// often the agent met a light at all.
    pub signal_entries: u64,
}

impl Evaluation {
    /// The evaluation made of greedy episodes' metrics, in order.
    pub fn of(metrics: impl IntoIterator<Item = EpisodeMetrics>) -> Evaluation {
        let mut eval = Evaluation::default();
        let mut sum = 0.0;
        for m in metrics {
            eval.episodes += 1;
            sum += m.avg_reward();
            eval.off_road += m.off_road as u64;
            eval.red_lights += m.red_lights as u64;
            eval.signal_entries += m.signal_entries as u64;
        }
        if eval.episodes > 0 {
            eval.avg_reward = sum / eval.episodes as f64;
        }
        eval
    }
}

/// The window of the moving average (Fig. 4, bottom row).
pub const MA_WINDOW: usize = 50;

/// The per-episode measures, by the names of `metrics.csv`'s first columns
/// (then one `att_X` column per attention).
pub const EPISODE_COLUMNS: &str =
    "episode,avg_reward,avg_reward_ma50,total_reward,off_road,red_lights,signal_entries";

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
