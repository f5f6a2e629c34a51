//! The episode loop: the whole of Fig. 1 and Table 1, one step at a time.
//!
//! [`Env`] is the world as the agent meets it (sense → attend → recognise →
//! state, then act → world → reward); [`run_episode`] ties it to a learner.

use glance_learn::Learner;
use glance_world::{Action, Attention, Location, Motor, PoseId, StepOutcome, World, WorldState};
use rand::Rng;

use crate::critic::Critic;
use crate::perception::Perception;

/// Motor and attention of every action index, so that a step decodes without division.
const DECODE: [(Motor, Attention); Action::COUNT] = {
    let motors = [Motor::F, Motor::TR, Motor::TL, Motor::N];
    let locs = [
        Some(Location::FL),
        Some(Location::FF),
        Some(Location::FR),
        Some(Location::L),
        Some(Location::F),
        Some(Location::R),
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

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The state perceived after the step (sₜ₊₁).
    pub state: usize,
    /// The critic's reward rₜ.
    pub reward: f64,
    /// What the motor action did.
    pub outcome: StepOutcome,
}

/// The environment of one agent: a world, its perception pipeline, its critic,
/// and the dynamic state of the current episode.
#[derive(Clone, Debug)]
pub struct Env<'a, P, R> {
    world: &'a World,
    critic: &'a Critic,
    perception: P,
    rng: R,
    ws: WorldState,
    state: usize,
}

impl<'a, P: Perception, R: Rng> Env<'a, P, R> {
    /// An environment whose world draws its randomness (starts, lights) from `rng`.
    /// Call [`Env::reset`] before the first step.
    pub fn new(world: &'a World, perception: P, critic: &'a Critic, rng: R) -> Self {
        let ws = world.initial_state();
        let mut env = Env {
            world,
            critic,
            perception,
            rng,
            ws,
            state: 0,
        };
        env.state = env.perception.perceive(world, &env.ws, Attention::NULL);
        env
    }

    /// Start an episode: a random start pose and light phases. The first state
    /// attends nothing, so its sign digit is 9.
    pub fn reset(&mut self) -> usize {
        self.ws = self.world.reset(&mut self.rng);
        self.state = self
            .perception
            .perceive(self.world, &self.ws, Attention::NULL);
        self.state
    }

    /// Put the agent at `pose` and perceive it with no attention (tests, demonstrations).
    pub fn place(&mut self, pose: PoseId) -> usize {
        self.world.place(&mut self.ws, pose);
        self.state = self
            .perception
            .perceive(self.world, &self.ws, Attention::NULL);
        self.state
    }

    /// The current state sₜ.
    pub fn state(&self) -> usize {
        self.state
    }

    /// The world's dynamic state (pose, light phases).
    pub fn world_state(&self) -> &WorldState {
        &self.ws
    }

    /// The world's dynamic state, to change (tests, demonstrations).
    pub fn world_state_mut(&mut self) -> &mut WorldState {
        &mut self.ws
    }

    /// The compiled world.
    pub fn world(&self) -> &'a World {
        self.world
    }

    /// The perception pipeline.
    pub fn perception(&self) -> &P {
        &self.perception
    }

    /// The world's random generator (for checkpoints).
    pub fn rng(&self) -> &R {
        &self.rng
    }

    /// Take augmented action `action` (index `motor × 7 + attention`) in the current state.
    ///
    /// The step is the paper's loop (Fig. 1, Table 1), after the learner chose aₜ = (m, b) from sₜ:
    /// 1. **world**: the motor action m moves the agent, red lights judged against
    ///    the lights the agent just perceived; then every light phase may flip;
    /// 2. **sense, attend, recognise, state**: the new percept, filtered by the
    ///    attention b chosen with m (Table 1 timing), becomes sₜ₊₁;
    /// 3. **reward**: the critic judges (sₜ, aₜ) and what the move did.
    #[inline(always)]
    pub fn step(&mut self, action: usize) -> Transition {
        let (motor, attention) = DECODE[action];
        let outcome = self.world.step(&mut self.ws, motor, &mut self.rng);
        let next = self.perception.perceive(self.world, &self.ws, attention);
        let reward = self.critic.reward(self.state, action, outcome);
        self.state = next;
        Transition {
            state: next,
            reward,
            outcome,
        }
    }
}

/// What happened in one episode.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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
        if self.steps == 0 {
            0.0
        } else {
            self.total_reward / self.steps as f64
        }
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
    /// What the step did.
    pub transition: Transition,
}

/// Run one episode of `steps` steps: reset `env`, then at every step the
/// learner picks aₜ from sₜ ([`Learner::act`], or the greedy action when
/// evaluating), [`Env::step`] runs the world, perception and critic, and the
/// learner updates Q(sₜ, aₜ) from rₜ and sₜ₊₁ ([`Learner::learn`]).
///
/// The loop sees states only as numbers from the environment's perception, so
/// a visual pipeline plugs in without changing it. `on_step`, when given, sees
/// every step.
#[inline]
pub fn run_episode<P, L, R>(
    env: &mut Env<'_, P, R>,
    learner: &mut L,
    mode: Mode,
    steps: usize,
    agent_rng: &mut R,
    mut on_step: Option<&mut dyn FnMut(&StepRecord)>,
) -> EpisodeMetrics
where
    P: Perception,
    L: Learner,
    R: Rng,
{
    let mut m = EpisodeMetrics::default();
    let mut s = env.reset();
    for _ in 0..steps {
        let a = match mode {
            Mode::Learn => learner.act(s, agent_rng),
            Mode::Evaluate => learner.greedy(s, agent_rng),
        };
        let before = on_step.is_some().then(|| env.world_state().clone());
        let t = env.step(a);
        if mode == Mode::Learn {
            learner.learn(s, a, t.reward, t.state, agent_rng);
        }
        m.total_reward += t.reward;
        m.steps += 1;
        m.off_road += t.outcome.off_road as u32;
        m.red_lights += t.outcome.red_light as u32;
        m.signal_entries += t.outcome.signal_entry as u32;
        m.attention[a % Attention::COUNT] += 1;
        if let (Some(before), Some(f)) = (before, on_step.as_mut()) {
            f(&StepRecord {
                before,
                state: s,
                action: a,
                transition: t,
            });
        }
        s = t.state;
    }
    m
}
