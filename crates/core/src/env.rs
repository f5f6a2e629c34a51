//! The episode loop: the whole of Fig. 1 and Table 1, one step at a time.
//!
//! [`Env`] is the world as the agent meets it; [`run_episode`] ties it to a
//! learner. Every run of glance, symbolic or visual, one cell or a set of
//! cells, learning or evaluating, goes through these two: the perception and
//! the action space are type parameters, so each preset is compiled into its
//! own loop with nothing paid for the generality.

use glance_learn::{Learner, Outcome, Outcomes};
use glance_world::{Motor, PoseId, StepOutcome, World, WorldState};
use rand::Rng;

use crate::action::{ActionSpace, Look};
use crate::critic::{Critic, Payoff};
use crate::metrics::EpisodeMetrics;
use crate::perception::Perception;

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The state perceived after the step (sₜ₊₁).
    pub state: usize,
    /// The critic's reward rₜ.
    pub reward: f64,
    /// What the motor action did.
    pub outcome: StepOutcome,
    /// The motor action taken.
    pub motor: Motor,
    /// The cells attended with it: they filtered the percept sₜ₊₁.
    pub look: Look,
}

/// The environment of one agent: a world, its perception pipeline, its action
/// space, its critic, and the dynamic state of the current episode.
#[derive(Clone, Debug)]
pub struct Env<'a, P, A, R> {
    world: &'a World,
    payoff: Payoff<'a>,
    perception: P,
    actions: A,
    rng: R,
    ws: WorldState,
    state: usize,
}

impl<'a, P: Perception, A: ActionSpace, R: Rng> Env<'a, P, A, R> {
    /// An environment whose world draws its randomness (starts, lights) from `rng`.
    /// Call [`Env::reset`] before the first step.
    pub fn new(world: &'a World, perception: P, actions: A, critic: &'a Critic, rng: R) -> Self {
        let ws = world.initial_state();
        let payoff = Payoff::new(critic, &actions, perception.n_states());
        let mut env = Env {
            world,
            payoff,
            perception,
            actions,
            rng,
            ws,
            state: 0,
        };
        let first = env.actions.first_look();
        env.state = env.perception.perceive(world, &env.ws, first);
        env
    }

    /// Start an episode: a random start pose and light phases. The first state
    /// attends nothing (its sign digits are 9), except for the oracle's.
    pub fn reset(&mut self) -> usize {
        self.world.reset_into(&mut self.ws, &mut self.rng);
        let first = self.actions.first_look();
        self.state = self.perception.perceive(self.world, &self.ws, first);
        self.state
    }

    /// Put the agent at `pose` and perceive it with the first look (tests, demonstrations).
    pub fn place(&mut self, pose: PoseId) -> usize {
        self.world.place(&mut self.ws, pose);
        let first = self.actions.first_look();
        self.state = self.perception.perceive(self.world, &self.ws, first);
        self.state
    }

    /// Continue from a saved moment: the world's dynamic state `ws`, perceived
    /// again with `look`, the look chosen at the step that led there (the first
    /// look after a reset). The random generator is the one the environment was
    /// made with ([`Env::new`]), and a perception that carries state must have
    /// been restored ([`Perception::restore`]) to what it held before that
    /// percept, so that the percept, and the state returned, are the saved ones
    /// (the Python package's pickling).
    pub fn restore(&mut self, ws: WorldState, look: Look) -> usize {
        self.ws = ws;
        self.state = self.perception.perceive(self.world, &self.ws, look);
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

    /// The world's dynamic state as one number ([`World::hidden_key`]), for
    /// learners with a critic over what the agent does not perceive.
    #[inline]
    pub fn hidden_key(&self) -> u64 {
        self.world.hidden_key(&self.ws)
    }

    /// The compiled world.
    pub fn world(&self) -> &'a World {
        self.world
    }

    /// The perception pipeline.
    pub fn perception(&self) -> &P {
        &self.perception
    }

    /// The perception pipeline, to restore (checkpoints).
    pub fn perception_mut(&mut self) -> &mut P {
        &mut self.perception
    }

    /// The action space.
    pub fn actions(&self) -> &A {
        &self.actions
    }

    /// The world's random generator (for checkpoints).
    pub fn rng(&self) -> &R {
        &self.rng
    }

    /// Take action `action` of the action space in the current state.
    ///
    /// The step is the paper's loop (Fig. 1, Table 1), after the learner chose
    /// aₜ = (m, b) from sₜ:
    /// 1. **act**: decode aₜ into the motor action m and the look b;
    /// 2. **world**: m moves the agent, red lights judged against the lights
    ///    the agent just perceived; then every light phase may flip;
    /// 3. **sense, attend, recognise, state**: the new percept, filtered by the
    ///    look b chosen with m (Table 1 timing), becomes sₜ₊₁;
    /// 4. **reward**: the critic judges (sₜ, m, b) and what the move did
    ///    (looked up in the critic compiled for this action space, [`Payoff`]).
    #[inline(always)]
    pub fn step(&mut self, action: usize) -> Transition {
        let (motor, look) = self.actions.decode(action);
        let outcome = self.world.step(&mut self.ws, motor, &mut self.rng);
        let next = self.perception.perceive(self.world, &self.ws, look);
        let reward = self.payoff.reward(self.state, action, outcome);
        self.state = next;
        Transition {
            state: next,
            reward,
            outcome,
            motor,
            look,
        }
    }
}

impl<'a, P: Perception, A: ActionSpace, R: Rng> Env<'a, P, A, R> {
    /// The state action `a`'s look would perceive in the world as it is now:
    /// after a step with `a`'s motor, what the agent would have seen had it
    /// taken `a` (the world moved as it did, since a look does not move it).
    /// Nothing changes. For stateless perceptions only (symbolic, signs): a
    /// stateful one would be advanced by the extra percept.
    pub fn would_see(&mut self, a: usize) -> usize {
        let (_, look) = self.actions.decode(a);
        self.perception.perceive(self.world, &self.ws, look)
    }

    /// The outcomes the last step's light flips could have had, for a critic
    /// that takes its targets' expectation over them
    /// ([`Learner::see_outcomes`]): every combination of the phases of the
    /// signalised intersections [`World::hidden_key`] reads after the step
    /// (at most [`EXPECTED_FLIP_LIGHTS`], the first ones in the key; the
    /// others stay as they came), each with its world key, how it comes
    /// about (of the lights the key also read before the step, in pose
    /// `pose_before` with phases `phase_before`, how many flipped and how
    /// many stayed; how many lights it starts reading) and the percept of
    /// each action with the motor `motor`. The learner weighs them
    /// ([`Outcome::probability`]). The first outcome is the one that
    /// happened. The world is left as it is. For stateless perceptions only,
    /// as [`Env::would_see`].
    pub fn outcomes(
        &mut self,
        pose_before: PoseId,
        phase_before: &[u8],
        motor: Motor,
        out: &mut Outcomes,
    ) {
        out.clear();
        let world = self.world;
        let after = self.ws.pose;
        // Per light varied: its intersection, its key bit, whether the key
        // read it before the step, and whether it flipped in the step.
        let mut varied = [(0usize, 0u32, false, false); EXPECTED_FLIP_LIGHTS];
        let mut n = 0;
        for (j, &was) in phase_before.iter().enumerate() {
            if n == EXPECTED_FLIP_LIGHTS {
                break;
            }
            if let Some(bit) = world.hidden_bit(after, j) {
                let known = world.hidden_bit(pose_before, j).is_some();
                let flipped = self.ws.phase.get(j) != Some(&was);
                varied[n] = (j, bit, known, flipped);
                n += 1;
            }
        }
        for a in 0..self.actions.n_actions() {
            if self.actions.decode(a).0 == motor {
                out.actions.push(a);
            }
        }
        let key = self.hidden_key();
        for mask in 0u32..1 << n {
            let mut o = Outcome {
                key,
                ..Outcome::default()
            };
            for (i, &(j, bit, known, flipped)) in varied[..n].iter().enumerate() {
                let other = mask >> i & 1 == 1;
                if other {
                    o.key ^= 1 << bit;
                    self.ws.phase[j] ^= 1;
                }
                match (known, flipped != other) {
                    (false, _) => o.new += 1,
                    (true, true) => o.flipped += 1,
                    (true, false) => o.stayed += 1,
                }
            }
            out.worlds.push(o);
            for &b in &out.actions {
                let (_, look) = self.actions.decode(b);
                out.states
                    .push(self.perception.perceive(world, &self.ws, look));
            }
            for (i, &(j, ..)) in varied[..n].iter().enumerate() {
                if mask >> i & 1 == 1 {
                    self.ws.phase[j] ^= 1;
                }
            }
        }
    }

    /// The critic's reward for action `a` in state `s` with a move that did `outcome`.
    pub fn would_pay(&self, s: usize, a: usize, outcome: StepOutcome) -> f64 {
        self.payoff.reward(s, a, outcome)
    }
}

/// The most signalised intersections whose flips [`Env::outcomes`] varies
/// (2⁸ outcomes a step).
pub const EXPECTED_FLIP_LIGHTS: usize = 8;

/// Whether the agent learns or is evaluated greedily.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Explore with the learner's policy and update Q after every step.
    Learn,
    /// The greedy policy, ties toward the lowest action index, no updates.
    Evaluate,
}

/// Something that watches an episode step by step (replays, state counts).
/// Its methods do nothing by default; `()` watches nothing, at no cost.
pub trait Observer {
    /// The episode started in `state` with the world `ws`.
    #[inline(always)]
    fn start(&mut self, _ws: &WorldState, _state: usize) {}
    /// In `state` the agent took `action`; `t` is what it did, `after` the world now.
    #[inline(always)]
    fn step(&mut self, _state: usize, _action: usize, _t: &Transition, _after: &WorldState) {}
}

impl Observer for () {}

/// Run one episode of `steps` steps: reset `env`, then at every step the
/// learner picks aₜ from sₜ ([`Learner::act`], or the greedy action when
/// evaluating), [`Env::step`] runs the world, perception and critic, and the
/// learner updates Q(sₜ, aₜ) from rₜ and sₜ₊₁ ([`Learner::learn`]). A learner
/// that [`Learner::wants_hidden`] is told the world's hidden state
/// ([`Env::hidden_key`]) after the reset and after every step, before it learns.
///
/// The loop sees states only as numbers from the environment's perception, so
/// a visual pipeline plugs in without changing it. `observer` sees every step.
#[inline]
pub fn run_episode<P, A, L, R, O>(
    env: &mut Env<'_, P, A, R>,
    learner: &mut L,
    mode: Mode,
    steps: usize,
    agent_rng: &mut R,
    observer: &mut O,
) -> EpisodeMetrics
where
    P: Perception,
    A: ActionSpace,
    L: Learner,
    R: Rng,
    O: Observer,
{
    let mut m = EpisodeMetrics::default();
    let mut s = env.reset();
    let hidden = mode == Mode::Learn && learner.wants_hidden();
    // Boxed, so that the loop of a learner that is not told carries one pointer.
    let mut told = hidden.then(|| Told::start(env, learner));
    observer.start(env.world_state(), s);
    for _ in 0..steps {
        let a = match mode {
            Mode::Learn => learner.act(s, agent_rng),
            Mode::Evaluate => learner.greedy(s, agent_rng),
        };
        let t = env.step(a);
        if mode == Mode::Learn {
            if let Some(told) = told.as_deref_mut() {
                learn_told(env, learner, s, a, &t, agent_rng, told);
            } else {
                learner.learn(s, a, t.reward, t.state, agent_rng);
            }
        }
        m.total_reward += t.reward;
        m.steps += 1;
        m.off_road += t.outcome.off_road as u32;
        m.red_lights += t.outcome.red_light as u32;
        m.signal_entries += t.outcome.signal_entry as u32;
        m.collisions += t.outcome.collision as u32;
        env.actions.count_look(a, &mut m.attention);
        observer.step(s, a, &t, env.world_state());
        s = t.state;
    }
    m
}

/// What [`learn_told`] carries from one step to the next.
#[derive(Default)]
struct Told {
    /// The learner also learns from the looks not taken.
    counterfactual: bool,
    /// The percepts the agent could have had now, had it looked elsewhere one
    /// step before (filled by that step's counterfactual looks).
    could: Vec<usize>,
    could_next: Vec<usize>,
    /// This step's actions with its motor and the state each one's look perceives.
    looks: Vec<(usize, usize)>,
    /// The learner takes its targets' expectation over the light flips.
    outcomes: bool,
    /// The world before this step (for [`Env::outcomes`]): pose and phases.
    pose_before: PoseId,
    phase_before: Vec<u8>,
    step_outcomes: Outcomes,
}

impl Told {
    /// At the start of an episode: tell the learner the world's hidden state.
    #[inline(never)]
    fn start<P, A, L, R>(env: &Env<'_, P, A, R>, learner: &mut L) -> Box<Told>
    where
        P: Perception,
        A: ActionSpace,
        L: Learner,
        R: Rng,
    {
        let mut told = Box::new(Told {
            counterfactual: learner.wants_counterfactuals(),
            outcomes: learner.wants_outcomes(),
            ..Told::default()
        });
        learner.see_hidden(env.hidden_key());
        told.remember(env.world_state());
        told
    }

    /// Keep the world as it is now, the world before the next step.
    fn remember(&mut self, ws: &WorldState) {
        if self.outcomes {
            self.pose_before = ws.pose;
            self.phase_before.clone_from(&ws.phase);
        }
    }
}

/// [`Learner::learn`] for a learner told the world's hidden state (kept out
/// of the episode loop, which pays one branch for it): the key after the
/// step, the step, then, for one that wants them, the looks with the step's
/// motor it did not take, and, for its critic, that motor from the percepts it
/// could have had.
#[inline(never)]
fn learn_told<P, A, L, R>(
    env: &mut Env<'_, P, A, R>,
    learner: &mut L,
    s: usize,
    a: usize,
    t: &Transition,
    agent_rng: &mut R,
    told: &mut Told,
) where
    P: Perception,
    A: ActionSpace,
    L: Learner,
    R: Rng,
{
    learner.see_hidden(env.hidden_key());
    if told.outcomes {
        env.outcomes(
            told.pose_before,
            &told.phase_before,
            t.motor,
            &mut told.step_outcomes,
        );
        learner.see_outcomes(&told.step_outcomes);
        told.remember(env.world_state());
    }
    learner.learn(s, a, t.reward, t.state, agent_rng);
    if !told.counterfactual {
        return;
    }
    // Each look of the step's motor is perceived once; only the rewards
    // depend on the state it is judged from.
    told.looks.clear();
    for b in 0..env.actions.n_actions() {
        if env.actions.decode(b).0 == t.motor {
            let next = if b == a { t.state } else { env.would_see(b) };
            told.looks.push((b, next));
        }
    }
    told.could_next.clear();
    for &(b, next) in &told.looks {
        if b != a {
            learner.learn_counterfactual(s, b, env.would_pay(s, b, t.outcome), next);
            if next != t.state && !told.could_next.contains(&next) {
                told.could_next.push(next);
            }
        }
    }
    for &o in &told.could {
        for &(b, next) in &told.looks {
            learner.learn_critic(o, b, env.would_pay(o, b, t.outcome), next);
        }
    }
    std::mem::swap(&mut told.could, &mut told.could_next);
}
