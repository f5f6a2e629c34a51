//! Replays of a trained agent: greedy episodes re-simulated deterministically
//! from a saved Q-table and configuration (the evaluation stream of SPEC §6),
//! step by step through the one loop, and where on the map the agent attended.

use std::collections::BTreeMap;

use glance_learn::{Agent, QTable};
use glance_world::{Attention, Content, Location, Pos, World, WorldState};

use crate::action::{ActionSpace, PaperActions};
use crate::env::{Env, Mode, Observer, Transition, run_episode};
use crate::perception::Perception;
use crate::setup::{Preset, STREAM_EVAL, Setup, SetupError, stream};

/// One step of an episode.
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

/// One greedy episode, step by step.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// The state the episode started in.
    pub first: usize,
    /// Every step, in order.
    pub steps: Vec<StepRecord>,
    /// The world after the last step.
    pub end: WorldState,
}

impl Episode {
    /// The world after `t` steps (0 ≤ t ≤ steps).
    pub fn world_at(&self, t: usize) -> &WorldState {
        self.steps.get(t).map_or(&self.end, |r| &r.before)
    }

    /// The state after `t` steps.
    pub fn state_at(&self, t: usize) -> usize {
        match t.checked_sub(1) {
            None => self.first,
            Some(i) => self.steps.get(i).map_or(self.first, |r| r.transition.state),
        }
    }
}

/// Records every step of an episode.
#[derive(Default)]
struct Recorder {
    ws: Option<WorldState>,
    first: usize,
    steps: Vec<StepRecord>,
}

impl Observer for Recorder {
    fn start(&mut self, ws: &WorldState, state: usize) {
        self.ws = Some(ws.clone());
        self.first = state;
        self.steps.clear();
    }

    fn step(&mut self, state: usize, action: usize, t: &Transition, after: &WorldState) {
        let before = self
            .ws
            .replace(after.clone())
            .unwrap_or_else(|| after.clone());
        self.steps.push(StepRecord {
            before,
            state,
            action,
            transition: *t,
        });
    }
}

fn episodes_of<P: Perception, A: ActionSpace>(
    setup: &Setup,
    perception: P,
    actions: A,
    q: &QTable,
    episodes: usize,
) -> Result<Vec<Episode>, SetupError> {
    let mut learner: Agent = setup.learner()?;
    if !learner.seed_values(q) {
        return Err(SetupError::Learner(format!(
            "the Q-table is {} × {}, this run's {} × {}",
            q.n_states(),
            q.n_actions(),
            setup.n_states(),
            setup.n_actions()
        )));
    }
    let mut env = Env::new(
        &setup.world,
        perception,
        actions,
        &setup.critic,
        stream(setup.config.seed, STREAM_EVAL),
    );
    // Greedy evaluation draws nothing for the agent; the generator only fills the slot.
    let mut rng = stream(setup.config.seed, STREAM_EVAL + 1);
    let mut out = Vec::with_capacity(episodes.min(1 << 12));
    for _ in 0..episodes {
        let mut rec = Recorder::default();
        run_episode(
            &mut env,
            &mut learner,
            Mode::Evaluate,
            setup.config.episode_steps,
            &mut rng,
            &mut rec,
        );
        out.push(Episode {
            first: rec.first,
            steps: rec.steps,
            end: env.world_state().clone(),
        });
    }
    Ok(out)
}

/// Run `episodes` greedy episodes of `q` on the evaluation stream: the same
/// episodes, step for step, as the run's own evaluation, through the run's own
/// preset (a visual run is replayed from pixels).
pub fn greedy_episodes(
    setup: &Setup,
    q: &QTable,
    episodes: usize,
) -> Result<Vec<Episode>, SetupError> {
    match setup.preset() {
        Preset::Paper => episodes_of(
            setup,
            setup.symbolic(STREAM_EVAL)?,
            PaperActions,
            q,
            episodes,
        ),
        Preset::Sets(_) => episodes_of(
            setup,
            setup.signs(STREAM_EVAL)?,
            setup.set_actions(),
            q,
            episodes,
        ),
        Preset::Visual(_) => {
            episodes_of(setup, setup.visual(STREAM_EVAL)?, PaperActions, q, episodes)
        }
        Preset::Roads(_) => episodes_of(
            setup,
            setup.road_view(STREAM_EVAL)?,
            setup.set_actions(),
            q,
            episodes,
        ),
        Preset::VisualRoads(_) => episodes_of(
            setup,
            setup.visual(STREAM_EVAL)?,
            setup.set_actions(),
            q,
            episodes,
        ),
    }
}

/// How often the agent attended, over greedy episodes: per map cell looked at,
/// and per cell the agent stood on when it looked, by location.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttentionMap {
    /// Looks that landed on each map cell.
    pub looked_at: BTreeMap<Pos, u64>,
    /// Per cell the agent stood on when it looked: counts by location (`FL FF FR L F R`).
    pub from: BTreeMap<Pos, [u64; 6]>,
    /// Steps per attended location `FL FF FR L F R`, and steps attending nothing (`N`).
    pub by_location: [u64; Attention::COUNT],
    /// Steps observed.
    pub steps: u64,
    /// Per map cell looked at: the looks that found there a light facing the
    /// agent, a car or a pedestrian, and nothing ([`FOUND`]), as
    /// [`World::content`] tells it after the move (what the attended percept held).
    pub found_at: BTreeMap<Pos, [u64; 3]>,
    /// Per attended location `FL FF FR L F R`: the looks that found a light,
    /// a road user and nothing.
    pub found_by_location: [[u64; 3]; 6],
    /// Steps with a collision, over the episodes observed.
    pub collisions: u64,
}

/// What a look can find, in the order of [`AttentionMap::found_at`].
pub const FOUND: [&str; 3] = ["light", "road user", "nothing"];

/// The index into [`FOUND`] of what is on a cell.
pub fn found_index(content: Content) -> usize {
    match content {
        Content::Sign(_) => 0,
        Content::Car | Content::Pedestrian => 1,
        Content::Nothing => 2,
    }
}

impl AttentionMap {
    /// Count the looks of `episodes`. The attention chosen with an action
    /// filters the percept after the move (Table 1), so a look at step t is
    /// taken from the pose after step t.
    pub fn of(world: &World, episodes: &[Episode]) -> AttentionMap {
        let mut m = AttentionMap::default();
        for ep in episodes {
            for (t, r) in ep.steps.iter().enumerate() {
                m.steps += 1;
                let look = r.transition.look;
                m.collisions += r.transition.outcome.collision as u64;
                if look.is_empty() {
                    m.by_location[Attention::NULL.index()] += 1;
                }
                let after = ep.world_at(t + 1);
                let pose = after.pose;
                for loc in look.locations() {
                    m.by_location[loc as usize] += 1;
                    let cell = world.cell_at(pose, loc);
                    *m.looked_at.entry(cell).or_default() += 1;
                    m.from.entry(world.pose(pose).0).or_default()[loc as usize] += 1;
                    let found = found_index(world.content(after, loc));
                    m.found_at.entry(cell).or_default()[found] += 1;
                    m.found_by_location[loc as usize][found] += 1;
                }
            }
        }
        m
    }

    /// The location looked at most often from `pos` (lowest on ties), with its count.
    pub fn main_location(&self, pos: Pos) -> Option<(Location, u64)> {
        let counts = self.from.get(&pos)?;
        let (i, n) = counts
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))?;
        (*n > 0).then(|| (Location::ALL[i], *n))
    }
}
