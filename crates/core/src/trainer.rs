//! The one training loop: learn for the configured episodes with a divergence
//! check after each, checkpoint and resume at any episode boundary, then
//! evaluate the greedy policy. Every preset (symbolic, k-set, oracle, visual)
//! runs through it.
//!
//! [`Run`] is the loop for one perception and action space, compiled per
//! preset; [`Trainer`] picks the preset a configuration asks for, once, and
//! forwards to it.

use std::sync::atomic::{AtomicBool, Ordering};

use glance_learn::{Agent, Learner, QTable};
use glance_world::WorldState;

use crate::action::{ActionSpace, PaperActions, SetActions};
use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::config::Config;
use crate::env::{Env, Mode, Observer, Transition, run_episode};
use crate::metrics::{EpisodeMetrics, Evaluation, Looks};
use crate::perception::visual::{AttentionStats, Visual};
use crate::perception::{Perception, PerceptionState, RoadView, Signs, Symbolic};
use crate::readout::{Decisions, decisions_of};
use crate::setup::{
    Preset, Rng, STREAM_AGENT, STREAM_EVAL, STREAM_WORLD, Setup, SetupError, stream,
};

/// What attention did in a visual run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VisionStats {
    /// While learning.
    pub learning: AttentionStats,
    /// During the greedy evaluation.
    pub evaluation: AttentionStats,
}

/// Everything a run produced.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The resolved configuration.
    pub config: Config,
    /// Per learning episode.
    pub episodes: Vec<EpisodeMetrics>,
    /// The learned Q-table.
    pub q: QTable,
    /// Per state, whether its greedy choice is decided or noise, when the
    /// learner keeps statistics (`decision_stats`, model-based learners);
    /// empty otherwise.
    pub decisions: Decisions,
    /// The greedy policy in evaluation.
    pub eval: Evaluation,
    /// Distinct states the greedy policy acted in during evaluation.
    pub eval_states: usize,
    /// For visual perception: how often attention found the light.
    pub vision: Option<VisionStats>,
    /// On a map with road users: where the greedy policy looked in each situation.
    pub looks: Option<Looks>,
}

/// Q-values or rewards became NaN or infinite: the run cannot go on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "{what} (episode {episode}): the rewards or the learning rate are too large for 64-bit numbers; lower them"
)]
pub struct Diverged {
    /// What became non-finite, and where.
    pub what: String,
    /// 1-based episode.
    pub episode: usize,
}

/// Why a run stopped before its end.
#[derive(Debug, thiserror::Error)]
pub enum TrainError<E> {
    #[error(transparent)]
    Diverged(#[from] Diverged),
    /// The run could not be set up or evaluated.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The per-episode hook (progress, checkpoint writing) failed.
    #[error("{0}")]
    Hook(E),
}

/// How [`Trainer::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ended {
    /// Every episode is done.
    Finished,
    /// The stop flag was set; the trainer holds the state after the last whole episode.
    Stopped,
}

/// Builds a perception for a random stream of the run (learning, evaluation).
type MakePerception<P> = fn(&Setup, u64) -> Result<P, SetupError>;

/// The training loop for one perception `P` and action space `A`.
pub struct Run<'a, P, A> {
    setup: &'a Setup,
    learner: Agent,
    env: Env<'a, P, A, Rng>,
    agent_rng: Rng,
    episodes: Vec<EpisodeMetrics>,
    make: MakePerception<P>,
}

/// Marks every state the agent acted in, and on a map with road users counts
/// where it looked in each situation.
struct Seen<'w> {
    states: Vec<bool>,
    looks: Option<(&'w glance_world::World, Looks)>,
}

impl Observer for Seen<'_> {
    #[inline]
    fn start(&mut self, _ws: &WorldState, _state: usize) {}

    #[inline]
    fn step(&mut self, state: usize, _action: usize, t: &Transition, after: &WorldState) {
        if let Some(v) = self.states.get_mut(state) {
            *v = true;
        }
        if let Some((world, looks)) = &mut self.looks {
            looks.count(world, after, t.look.0);
        }
    }
}

impl<'a, P: Perception, A: ActionSpace> Run<'a, P, A> {
    fn new(setup: &'a Setup, actions: A, make: MakePerception<P>) -> Result<Self, SetupError> {
        Ok(Run {
            learner: setup.learner()?,
            env: Env::new(
                &setup.world,
                make(setup, STREAM_WORLD)?,
                actions,
                &setup.critic,
                stream(setup.config.seed, STREAM_WORLD),
            ),
            agent_rng: stream(setup.config.seed, STREAM_AGENT),
            episodes: Vec::with_capacity(setup.config.episodes.min(1 << 16)),
            setup,
            make,
        })
    }

    fn resume(
        setup: &'a Setup,
        actions: A,
        make: MakePerception<P>,
        ckpt: &Checkpoint,
    ) -> Result<Self, CheckpointError> {
        if ckpt.config != setup.config {
            return Err(CheckpointError(
                "the checkpoint belongs to another configuration".into(),
            ));
        }
        let fresh = setup
            .learner()
            .map_err(|e| CheckpointError(format!("its run cannot be set up: {e}")))?;
        let learner = fresh
            .restore(ckpt.agent.clone())
            .map_err(|e| CheckpointError(format!("its learner does not fit: {e}")))?;
        let perception = make(setup, STREAM_WORLD)
            .map_err(|e| CheckpointError(format!("its run cannot be set up: {e}")))?;
        let mut env = Env::new(
            &setup.world,
            perception,
            actions,
            &setup.critic,
            ckpt.world_rng.clone(),
        );
        // After the environment's first percept, which a fresh run made too.
        env.perception_mut()
            .restore(&ckpt.perception)
            .map_err(|e| CheckpointError(format!("its perception does not fit: {e}")))?;
        Ok(Run {
            learner,
            env,
            agent_rng: ckpt.agent_rng.clone(),
            episodes: ckpt.metrics.clone(),
            setup,
            make,
        })
    }

    fn done(&self) -> usize {
        self.episodes.len()
    }

    fn episode(&mut self) -> Result<(), Diverged> {
        let cfg = &self.setup.config;
        let ep = self.done();
        self.learner.begin_episode(ep, cfg.episodes);
        let m = run_episode(
            &mut self.env,
            &mut self.learner,
            Mode::Learn,
            cfg.episode_steps,
            &mut self.agent_rng,
            &mut (),
        );
        self.learner.end_episode();
        if let Some(d) = self.learner.divergence() {
            return Err(Diverged {
                what: format!(
                    "Q({}, {}) became {} at step {}",
                    self.env.perception().format(d.state),
                    self.env.actions().name(d.action),
                    d.value,
                    d.update + 1
                ),
                episode: ep + 1,
            });
        }
        if !m.total_reward.is_finite() {
            return Err(Diverged {
                what: format!("the rewards of the episode add up to {}", m.total_reward),
                episode: ep + 1,
            });
        }
        self.episodes.push(m);
        Ok(())
    }

    fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            config: self.setup.config.clone(),
            episode: self.done(),
            agent: self.learner.state(),
            world_rng: self.env.rng().clone(),
            agent_rng: self.agent_rng.clone(),
            metrics: self.episodes.clone(),
            perception: self.env.perception().save(),
        }
    }

    /// The greedy policy for `eval_episodes` episodes on the evaluation stream:
    /// the evaluation, the distinct states acted in, the perception after it,
    /// and (maps with road users) where it looked.
    #[allow(clippy::type_complexity)]
    fn evaluate(&self) -> Result<(Evaluation, usize, PerceptionState, Option<Looks>), SetupError> {
        let cfg = &self.setup.config;
        let mut learner = self.learner.clone();
        let mut env = Env::new(
            &self.setup.world,
            (self.make)(self.setup, STREAM_EVAL)?,
            self.env.actions().clone(),
            &self.setup.critic,
            stream(cfg.seed, STREAM_EVAL),
        );
        // Greedy evaluation draws nothing for the agent; the generator only fills the slot.
        let mut unused = stream(cfg.seed, STREAM_EVAL + 1);
        let world = &self.setup.world;
        let mut seen = Seen {
            states: vec![false; env.perception().n_states()],
            looks: world.has_road_users().then(|| (world, Looks::default())),
        };
        let eval = Evaluation::of((0..cfg.eval_episodes).map(|_| {
            run_episode(
                &mut env,
                &mut learner,
                Mode::Evaluate,
                cfg.episode_steps,
                &mut unused,
                &mut seen,
            )
        }));
        let states = seen.states.iter().filter(|&&v| v).count();
        Ok((
            eval,
            states,
            env.perception().save(),
            seen.looks.map(|(_, l)| l),
        ))
    }

    fn finish(self) -> Result<RunResult, SetupError> {
        let (eval, eval_states, after, looks) = self.evaluate()?;
        let vision = match (self.env.perception().save(), after) {
            (
                PerceptionState::Visual {
                    stats: learning, ..
                },
                PerceptionState::Visual {
                    stats: evaluation, ..
                },
            ) => Some(VisionStats {
                learning,
                evaluation,
            }),
            _ => None,
        };
        Ok(RunResult {
            config: self.setup.config.clone(),
            episodes: self.episodes,
            q: self.learner.q().clone(),
            decisions: decisions_of(&self.learner),
            eval,
            eval_states,
            vision,
            looks,
        })
    }
}

/// A run in progress, of whichever preset its configuration names: the
/// learner, its environment, its random streams and the metrics so far. It can
/// be checkpointed after any episode and resumed from the checkpoint to the
/// same end.
pub enum Trainer<'a> {
    /// The paper's symbolic states and 28 actions.
    Paper(Run<'a, Symbolic, PaperActions>),
    /// Sets of at most k cells, or the oracle.
    Sets(Run<'a, Signs, SetActions>),
    /// Pixels, the paper's actions (boxed: the pipeline's buffers are large).
    Visual(Box<Run<'a, Visual, PaperActions>>),
    /// A map with road users: attended cells and their contents, any sight.
    Roads(Run<'a, RoadView, SetActions>),
    /// Pixels on a map with road users: the road-user states of one cell.
    VisualRoads(Box<Run<'a, Visual, SetActions>>),
}

/// Forward a call to the run inside, whatever its preset.
macro_rules! each {
    ($self:expr, $run:ident => $body:expr) => {
        match $self {
            Trainer::Paper($run) => $body,
            Trainer::Sets($run) => $body,
            Trainer::Visual($run) => $body,
            Trainer::Roads($run) => $body,
            Trainer::VisualRoads($run) => $body,
        }
    };
}

impl<'a> Trainer<'a> {
    /// A fresh run.
    pub fn new(setup: &'a Setup) -> Result<Trainer<'a>, SetupError> {
        Ok(match setup.preset() {
            Preset::Paper => Trainer::Paper(Run::new(setup, PaperActions, Setup::symbolic)?),
            Preset::Sets(_) => Trainer::Sets(Run::new(setup, setup.set_actions(), Setup::signs)?),
            Preset::Visual(_) => {
                Trainer::Visual(Box::new(Run::new(setup, PaperActions, Setup::visual)?))
            }
            Preset::Roads(_) => {
                Trainer::Roads(Run::new(setup, setup.set_actions(), Setup::road_view)?)
            }
            Preset::VisualRoads(_) => Trainer::VisualRoads(Box::new(Run::new(
                setup,
                setup.set_actions(),
                Setup::visual,
            )?)),
        })
    }

    /// Continue from `ckpt`, which must belong to this setup's configuration.
    pub fn resume(setup: &'a Setup, ckpt: &Checkpoint) -> Result<Trainer<'a>, CheckpointError> {
        Ok(match setup.preset() {
            Preset::Paper => {
                Trainer::Paper(Run::resume(setup, PaperActions, Setup::symbolic, ckpt)?)
            }
            Preset::Sets(_) => {
                Trainer::Sets(Run::resume(setup, setup.set_actions(), Setup::signs, ckpt)?)
            }
            Preset::Visual(_) => Trainer::Visual(Box::new(Run::resume(
                setup,
                PaperActions,
                Setup::visual,
                ckpt,
            )?)),
            Preset::Roads(_) => Trainer::Roads(Run::resume(
                setup,
                setup.set_actions(),
                Setup::road_view,
                ckpt,
            )?),
            Preset::VisualRoads(_) => Trainer::VisualRoads(Box::new(Run::resume(
                setup,
                setup.set_actions(),
                Setup::visual,
                ckpt,
            )?)),
        })
    }

    /// The setup this run belongs to.
    pub fn setup(&self) -> &'a Setup {
        each!(self, r => r.setup)
    }

    /// Episodes completed.
    pub fn done(&self) -> usize {
        each!(self, r => r.done())
    }

    /// Every episode of the configuration is done.
    pub fn finished(&self) -> bool {
        self.done() >= self.setup().config.episodes
    }

    /// The metrics of every completed episode.
    pub fn metrics(&self) -> &[EpisodeMetrics] {
        each!(self, r => &r.episodes)
    }

    /// The learner as it is now.
    pub fn learner(&self) -> &Agent {
        each!(self, r => &r.learner)
    }

    /// Learn for one more episode; its metrics.
    pub fn episode(&mut self) -> Result<&EpisodeMetrics, Diverged> {
        each!(self, r => r.episode())?;
        let last = self.done() - 1;
        Ok(&self.metrics()[last])
    }

    /// Learn until every episode is done or `stop` is set (checked before each
    /// episode); `after` runs after each episode (progress, checkpoints) and
    /// stops the run with its error.
    pub fn run<E>(
        &mut self,
        stop: &AtomicBool,
        mut after: impl FnMut(&Trainer<'a>) -> Result<(), E>,
    ) -> Result<Ended, TrainError<E>> {
        while !self.finished() {
            if stop.load(Ordering::Relaxed) {
                return Ok(Ended::Stopped);
            }
            self.episode()?;
            after(self).map_err(TrainError::Hook)?;
        }
        Ok(Ended::Finished)
    }

    /// The whole learning state now.
    pub fn checkpoint(&self) -> Checkpoint {
        each!(self, r => r.checkpoint())
    }

    /// Evaluate the greedy policy and hand over the results.
    pub fn finish(self) -> Result<RunResult, SetupError> {
        match self {
            Trainer::Paper(r) => r.finish(),
            Trainer::Sets(r) => r.finish(),
            Trainer::Visual(r) => r.finish(),
            Trainer::Roads(r) => r.finish(),
            Trainer::VisualRoads(r) => r.finish(),
        }
    }
}

/// Learn for `config.episodes` episodes, then evaluate; `progress` is called after every episode.
pub fn train(
    setup: &Setup,
    progress: &(dyn Fn() + Sync),
) -> Result<RunResult, TrainError<std::convert::Infallible>> {
    let mut trainer = Trainer::new(setup)?;
    trainer.run(&AtomicBool::new(false), |_| {
        progress();
        Ok(())
    })?;
    Ok(trainer.finish()?)
}
