//! The episode loop: one function that runs the whole of Fig. 1 and Table 1.

use glance_learn::Learner;
use glance_world::{Action, Attention, Motor, StepOutcome, World, WorldState};
use rand::Rng;

use crate::critic::Critic;
use crate::perception::Perception;

/// Motor and attention of every action index, so that the loop decodes without division.
const DECODE: [(Motor, Attention); Action::COUNT] = {
    let motors = [Motor::F, Motor::TR, Motor::TL, Motor::N];
    let locs = [
        Some(glance_world::Location::FL),
        Some(glance_world::Location::FF),
        Some(glance_world::Location::FR),
        Some(glance_world::Location::L),
        Some(glance_world::Location::F),
        Some(glance_world::Location::R),
        None,
    ];
    let mut out = [(Motor::F, Attention(None)); Action::COUNT];
    let mut i = 0;
    while i < Action::COUNT {
        out[i] = (motors[i / 7], Attention(locs[i % 7]));
        i += 1;
    }
    out
};

/// What happened in one episode.
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// How often each attention was chosen, in the order `FL FF FR L F R N`.
    pub attention: [u32; Attention::COUNT],
}

impl EpisodeMetrics {
    /// Average reward per step (Fig. 4, top row).
    pub fn avg_reward(&self) -> f64 {
        if self.steps == 0 { 0.0 } else { self.total_reward / self.steps as f64 }
    }
}

/// Whether the agent learns or is evaluated greedily.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Explore with the learner's policy and update Q after every step.
    Learn,
    /// The greedy policy, ties toward the lowest action index, no updates.
    Evaluate,
}

/// One step of an episode, for replays and tests.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRecord {
    /// The world before the action.
    pub before: WorldState,
    /// The state the agent acted in.
    pub state: usize,
    /// The action index.
    pub action: usize,
    /// The critic's reward.
    pub reward: f64,
    /// What the motor action did.
    pub outcome: StepOutcome,
    /// The state perceived after the action.
    pub next_state: usize,
}

/// Run one episode of `steps` steps.
///
/// Each step is the paper's loop (Fig. 1, Table 1):
/// 1. **sense, attend, recognise, state**: the percept of the world as it is now,
///    filtered by the attention chosen at the previous step, becomes state sₜ
///    (the episode's first state attends nothing);
/// 2. **act**: the learner picks aₜ = (m, b) from sₜ;
/// 3. **world**: the motor action m moves the agent (red lights judged against
///    the lights just perceived), then every light phase may flip;
/// 4. **perceive** sₜ₊₁ with the attention b chosen in step 2 (Table 1 timing);
/// 5. **reward**: the critic judges (sₜ, aₜ) and what the move did;
/// 6. **learn**: the learner updates Q(sₜ, aₜ) from rₜ and sₜ₊₁.
///
/// The loop sees states only as numbers from `perception`, so a visual pipeline
/// plugs in without changing it. `on_step`, when given, sees every step.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn run_episode<P, L, R>(
    world: &World,
    perception: &mut P,
    critic: &Critic,
    learner: &mut L,
    mode: Mode,
    steps: usize,
    world_rng: &mut R,
    agent_rng: &mut R,
    mut on_step: Option<&mut dyn FnMut(&StepRecord)>,
) -> EpisodeMetrics
where
    P: Perception,
    L: Learner,
    R: Rng,
{
    let mut ws = world.reset(world_rng);
    let mut m = EpisodeMetrics::default();
    let mut s = perception.perceive(world, &ws, Attention::NULL);
    for _ in 0..steps {
        let a = match mode {
            Mode::Learn => learner.act(s, agent_rng),
            Mode::Evaluate => learner.q().greedy(s),
        };
        let (motor, attention) = DECODE[a];
        let before = on_step.is_some().then(|| ws.clone());
        let outcome = world.step(&mut ws, motor, world_rng);
        let s_next = perception.perceive(world, &ws, attention);
        let r = critic.reward(s, a, outcome);
        if mode == Mode::Learn {
            learner.learn(s, a, r, s_next);
        }
        m.total_reward += r;
        m.steps += 1;
        m.off_road += outcome.off_road as u32;
        m.red_lights += outcome.red_light as u32;
        m.signal_entries += outcome.signal_entry as u32;
        m.attention[attention.index()] += 1;
        if let (Some(before), Some(f)) = (before, on_step.as_mut()) {
            f(&StepRecord {
                before,
                state: s,
                action: a,
                reward: r,
                outcome,
                next_state: s_next,
            });
        }
        s = s_next;
    }
    m
}
