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
    /// Steps with a collision with a car or a pedestrian (maps with road users).
    #[serde(default)]
    pub collisions: u32,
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
    /// Collisions with road users in all evaluation episodes.
    pub collisions: u64,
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
            eval.collisions += m.collisions as u64;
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

/// What was in the field of view when the agent looked, by ground truth: the
/// situations of the road-users experiment's table (situation × attended location).
pub const SITUATIONS: [&str; 4] = ["nothing", "light", "traffic", "light+traffic"];

/// Where the greedy agent looked in each situation, on a map with road users.
///
/// A look chosen at step t filters the percept after the move (Table 1), so it
/// is counted in the situation of the world after step t: whether a light
/// facing the agent is among its six cells (`light`), a car or a pedestrian
/// (`traffic`), both, or neither.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Looks {
    /// Per situation ([`SITUATIONS`]): steps.
    pub steps: [u64; 4],
    /// Per situation: looks per location `FL FF FR L F R`, then steps attending nothing (`N`).
    pub at: [[u64; Attention::COUNT]; 4],
    /// Per situation: attended cells that held the light facing the agent.
    pub on_light: [u64; 4],
    /// Per situation: attended cells that held a car or a pedestrian.
    pub on_traffic: [u64; 4],
}

impl Looks {
    /// Count one step whose look `look` (bit i for location i) landed on the world `ws`.
    pub fn count(&mut self, world: &glance_world::World, ws: &glance_world::WorldState, look: u8) {
        use glance_world::{Content, Location};
        let mut light = false;
        let mut traffic = false;
        let mut contents = [Content::Nothing; 6];
        for loc in Location::ALL {
            let c = world.content(ws, loc);
            contents[loc as usize] = c;
            match c {
                Content::Sign(_) => light = true,
                Content::Car | Content::Pedestrian => traffic = true,
                Content::Nothing => {}
            }
        }
        let s = light as usize | (traffic as usize) << 1;
        self.steps[s] += 1;
        if look & 63 == 0 {
            self.at[s][Attention::NULL.index()] += 1;
        }
        for (i, c) in contents.iter().enumerate() {
            if look >> i & 1 == 1 {
                self.at[s][i] += 1;
                match c {
                    Content::Sign(_) => self.on_light[s] += 1,
                    Content::Car | Content::Pedestrian => self.on_traffic[s] += 1,
                    Content::Nothing => {}
                }
            }
        }
    }

    /// The counts of `self` and `other` together.
    pub fn add(&mut self, other: &Looks) {
        for s in 0..4 {
            self.steps[s] += other.steps[s];
            self.on_light[s] += other.on_light[s];
            self.on_traffic[s] += other.on_traffic[s];
            for i in 0..Attention::COUNT {
                self.at[s][i] += other.at[s][i];
            }
        }
    }
}
