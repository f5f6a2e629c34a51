//! A run ready to go: a configuration resolved, once, into a world, a critic,
//! the rules the read-out compares with, and the preset of the one loop it runs.

use std::path::Path;
use std::sync::Arc;

use glance_learn::{Agent, QTable};
use glance_vision::VisionError;
use glance_world::{Map, MapErrors, Motor, World, builtin, builtin_names};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::action::{ActionSpace, Look, PaperActions, SetActions, Sight};
use crate::config::{Config, ConfigError, CriticKind, LearnerKind, PerceptionKind};
use crate::critic::{
    Critic, ROAD_USERS_NAME, ROAD_USERS_RULES, Rule, RulesError, StateFormat, TABLE2_NAME,
    TABLE2_RULES, parse_rules_for,
};
use crate::env::Env;
use crate::layout::Layout;
use crate::perception::visual::{AttentionMode, Classifiers, Visual, VisualParams};
use crate::perception::{Perception, RoadView, Signs, Symbolic};

/// The random generator of every stream.
pub type Rng = Xoshiro256PlusPlus;

/// The random stream for the world while learning.
pub const STREAM_WORLD: u64 = 1;
/// The random stream for the agent's exploration.
pub const STREAM_AGENT: u64 = 2;
/// The random stream for the world during evaluation, apart from training's.
pub const STREAM_EVAL: u64 = 3;

/// Light flip probability when neither the command line, the configuration nor the map sets one.
pub const DEFAULT_LIGHT_FLIP_P: f64 = 0.1;

/// The generator for one stream of a seeded run.
pub fn stream(seed: u64, stream: u64) -> Rng {
    Rng::seed_from_u64(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Anything that stops a run from being set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Map(#[from] MapErrors),
    #[error(transparent)]
    Rules(#[from] RulesError),
    #[error("map {0:?} is neither a built-in map ({names}) nor a readable file: {1}", names = builtin_names().collect::<Vec<_>>().join(", "))]
    MapFile(String, std::io::Error),
    #[error("{0}: cannot read the rules file: {1}")]
    RulesFile(String, std::io::Error),
    #[error("the visual perception cannot start: {0}")]
    Vision(#[from] VisionError),
    #[error("the learner cannot be built: {0}")]
    Learner(String),
}

/// A built-in map by name, or a map file by path.
pub fn load_map(name: &str) -> Result<Map, SetupError> {
    if let Some(map) = builtin(name) {
        return Ok(map?);
    }
    let src = crate::io::read_text(Path::new(name))
        .map_err(|e| SetupError::MapFile(name.to_string(), e))?;
    Ok(Map::parse(name, &src)?)
}

/// The map a configuration runs on: its `map`, with the road-user keys
/// `cars`, `car_red_run_p` and `pedestrian_p` of the configuration in place
/// of the map's own where they are set (as `light_flip_p` is resolved in
/// [`Setup::new`]), checked against the map's grid.
pub fn map_of(config: &Config) -> Result<Map, SetupError> {
    let mut map = load_map(&config.map)?;
    let refuse = |msg: String| Err(SetupError::Config(ConfigError(msg)));
    if let Some(cars) = config.cars {
        let free = map.lane_count().saturating_sub(1);
        if cars as usize > free {
            return refuse(format!(
                "cars = {cars}: map {} has {free} free lane(s) (two per road cell off a junction, one of them the agent's); give fewer cars",
                config.map
            ));
        }
        map.cars = cars;
    }
    if let Some(p) = config.car_red_run_p {
        map.car_red_run_p = p;
    }
    if let Some(p) = config.pedestrian_p {
        if p > 0.0 && map.crossings().is_empty() {
            return refuse(format!(
                "pedestrian_p = {p}: map {} has no crossing cell (`=` on a road cell next to a junction) for pedestrians to step onto",
                config.map
            ));
        }
        map.pedestrian_p = p;
    }
    Ok(map)
}

/// The rules of a configuration: its file, or the built-in Table 2 when `path` is empty.
pub fn load_rules(path: &str) -> Result<Vec<Rule>, SetupError> {
    load_rules_for(path, StateFormat::Paper)
}

/// The rules of a configuration whose states are in `format`: its file, or
/// when `path` is empty the built-in rules of that format (Table 2 for the
/// paper's states, `rules/road-users.toml` for a map with road users).
pub fn load_rules_for(path: &str, format: StateFormat) -> Result<Vec<Rule>, SetupError> {
    if path.is_empty() {
        return Ok(match format {
            StateFormat::Paper => parse_rules_for(TABLE2_NAME, TABLE2_RULES, format)?,
            StateFormat::RoadUsers => parse_rules_for(ROAD_USERS_NAME, ROAD_USERS_RULES, format)?,
        });
    }
    let src = crate::io::read_text(Path::new(path))
        .map_err(|e| SetupError::RulesFile(path.to_string(), e))?;
    Ok(parse_rules_for(path, &src, format)?)
}

/// Which instance of the one loop a configuration runs: a perception and an
/// action space (SPEC §8, §9).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// The paper's: seven-digit symbolic states, 28 actions.
    Paper,
    /// The bottleneck's: k sign digits and sets of at most k cells, or the oracle.
    Sets(Sight),
    /// Pixels through the visual pipeline, the paper's 28 actions.
    Visual(AttentionMode),
    /// A map with other road users: the attended cells and what is on each
    /// ([`RoadView`]), with the sets of at most k cells (k = 1: the paper's 28
    /// actions), or the oracle.
    Roads(Sight),
    /// Pixels on a map with other road users: the [`RoadView`] states of
    /// k = 1 read from rendered frames, the paper's 28 actions (as the sets
    /// of one cell).
    VisualRoads(AttentionMode),
}

impl Preset {
    /// The preset a (validated) configuration asks for on a map without road
    /// users (on a map with them, symbolic runs are [`Preset::Roads`]).
    pub fn of(config: &Config) -> Preset {
        match config.perception {
            PerceptionKind::Visual => Preset::Visual(AttentionMode::TopDown),
            PerceptionKind::VisualBottomUp => Preset::Visual(AttentionMode::BottomUp),
            PerceptionKind::Symbolic => match config.sight() {
                Sight::Cells(1) => Preset::Paper,
                sight => Preset::Sets(sight),
            },
        }
    }

    /// States are the paper's seven digits and actions its 28: Table 2 and the
    /// rule critic apply, and the Q-table is written as `qtable.json`.
    pub fn paper_shaped(self) -> bool {
        !matches!(
            self,
            Preset::Sets(_) | Preset::Roads(_) | Preset::VisualRoads(_)
        )
    }

    /// The perception reads pixels.
    pub fn visual(self) -> bool {
        matches!(self, Preset::Visual(_) | Preset::VisualRoads(_))
    }

    /// A run of this preset keeps its Q-table as `qtable.json`: the paper's
    /// states, or a map with road users' ([`Setup::layout`]); the bottleneck's
    /// sight runs on the paper's maps keep `policy.csv` instead.
    pub fn keeps_qtable(self) -> bool {
        !matches!(self, Preset::Sets(_))
    }
}

/// A run ready to go: the resolved configuration and what it names.
#[derive(Clone, Debug)]
pub struct Setup {
    /// The configuration with every value resolved (written as `config.toml`).
    pub config: Config,
    /// The compiled world.
    pub world: World,
    /// The critic.
    pub critic: Critic,
    /// The rules the read-out compares the greedy policy with: the
    /// configuration's rules file, else Table 2 (under both critics).
    pub rules: Vec<Rule>,
    /// Values to start learning from instead of `q_init` (knowledge transfer).
    pub initial: Option<QTable>,
    preset: Preset,
    classifiers: Option<Arc<Classifiers>>,
}

impl Setup {
    /// Check the configuration, load its map and rules, resolve
    /// `light_flip_p`, and (for visual perception) train the classifiers.
    pub fn new(config: Config) -> Result<Setup, SetupError> {
        Setup::build(config, None)
    }

    /// [`Setup::new`] with visual classifiers trained elsewhere (shared by the
    /// seeds of an experiment); ignored for symbolic perception.
    pub fn with_classifiers(
        config: Config,
        classifiers: Arc<Classifiers>,
    ) -> Result<Setup, SetupError> {
        Setup::build(config, Some(classifiers))
    }

    fn build(mut config: Config, shared: Option<Arc<Classifiers>>) -> Result<Setup, SetupError> {
        config.validate()?;
        let map = map_of(&config)?;
        let p = config
            .light_flip_p
            .or(map.light_flip_p)
            .unwrap_or(DEFAULT_LIGHT_FLIP_P);
        config.light_flip_p = Some(p);
        let world = World::new(map, p).with_hidden_radius(config.hidden_radius);
        let asymmetric = LearnerKind::PRIVILEGED.contains(&config.learner);
        if asymmetric && !world.hidden_key_fits() {
            return Err(SetupError::Config(ConfigError(format!(
                "learner = \"{}\": its critic keys the world's hidden state by the agent's pose and one bit per light, which map {} cannot give{}; choose another learner",
                config.learner.name(),
                config.map,
                if world.has_road_users() {
                    " (it has road users, whose places and plans are hidden state too)".to_string()
                } else {
                    format!(
                        " (it reads {} signalised intersections in one pose; at most {} fit: set hidden_radius lower)",
                        world.hidden_lights(),
                        glance_world::HIDDEN_KEY_LIGHTS
                    )
                }
            ))));
        }
        if asymmetric && config.expected_flips {
            if config.perception != PerceptionKind::Symbolic {
                return Err(SetupError::Config(ConfigError(format!(
                    "expected_flips = true with perception = \"{}\": the expectation perceives every outcome of the lights' flips, which only symbolic perception can do without drawing the view again; use perception = \"symbolic\" or expected_flips = false",
                    config.perception.name()
                ))));
            }
            if world.hidden_lights() > crate::env::EXPECTED_FLIP_LIGHTS {
                return Err(SetupError::Config(ConfigError(format!(
                    "expected_flips = true on map {}: its critic reads {} signalised intersections in one pose, and the expectation over their flips takes at most {} (2^{} outcomes a step); set hidden_radius lower, or expected_flips = false",
                    config.map,
                    world.hidden_lights(),
                    crate::env::EXPECTED_FLIP_LIGHTS,
                    crate::env::EXPECTED_FLIP_LIGHTS
                ))));
            }
        }
        if config.learner == LearnerKind::AsymmetricLooks
            && config.perception != PerceptionKind::Symbolic
        {
            return Err(SetupError::Config(ConfigError(format!(
                "learner = \"asymmetric-looks\" with perception = \"{}\": it learns from the looks it did not take, which only symbolic perception can show without drawing the view again; use perception = \"symbolic\" or learner = \"asymmetric\"",
                config.perception.name()
            ))));
        }
        let preset = match Preset::of(&config) {
            Preset::Paper if world.has_road_users() => Preset::Roads(Sight::Cells(1)),
            Preset::Sets(sight) if world.has_road_users() => Preset::Roads(sight),
            Preset::Visual(mode) if world.has_road_users() => Preset::VisualRoads(mode),
            preset => preset,
        };
        let format = if world.has_road_users() {
            StateFormat::RoadUsers
        } else {
            StateFormat::Paper
        };
        let rules = load_rules_for(&config.rules, format)?;
        let chooses = !matches!(
            preset,
            Preset::Sets(Sight::Oracle) | Preset::Roads(Sight::Oracle)
        );
        let critic = match config.critic {
            CriticKind::Rules => Critic::rules_over(&rules, &config, format.n_states()),
            CriticKind::Traffic => Critic::traffic(&config, chooses),
        };
        let classifiers = match preset {
            Preset::Visual(mode) | Preset::VisualRoads(mode) => Some(match shared {
                Some(c) => c,
                None => {
                    let vp = visual_params(&config, mode, world.has_road_users());
                    let seed = config.classifier_seed.unwrap_or(config.seed);
                    Arc::new(Classifiers::train(&vp, seed)?)
                }
            }),
            _ => None,
        };
        Ok(Setup {
            world,
            critic,
            rules,
            config,
            initial: None,
            preset,
            classifiers,
        })
    }

    /// Which instance of the loop this run is.
    pub fn preset(&self) -> Preset {
        self.preset
    }

    /// The visual pipeline's parameters (for symbolic runs, the top-down
    /// defaults; on a map with road users, with them).
    pub fn visual_params(&self) -> VisualParams {
        let mode = match self.preset {
            Preset::Visual(mode) | Preset::VisualRoads(mode) => mode,
            _ => AttentionMode::TopDown,
        };
        visual_params(&self.config, mode, self.world.has_road_users())
    }

    /// The trained classifiers of a visual run.
    pub fn classifiers(&self) -> Option<&Arc<Classifiers>> {
        self.classifiers.as_ref()
    }

    /// The symbolic perception of the paper's states.
    pub fn symbolic(&self, _stream: u64) -> Result<Symbolic, SetupError> {
        Ok(Symbolic)
    }

    /// The bottleneck's perception: as many sign digits as the sight has.
    pub fn signs(&self, _stream: u64) -> Result<Signs, SetupError> {
        Ok(Signs::new(self.config.sight().digits()))
    }

    /// The state of a map with road users, for this run's sight.
    pub fn road_view(&self, _stream: u64) -> Result<RoadView, SetupError> {
        Ok(RoadView::new(self.config.sight()))
    }

    /// The visual perception whose frames (noise, lighting) come from `stream` of the seed.
    pub fn visual(&self, stream: u64) -> Result<Visual, SetupError> {
        let classifiers = match &self.classifiers {
            Some(c) => c.clone(),
            None => {
                let seed = self.config.classifier_seed.unwrap_or(self.config.seed);
                Arc::new(Classifiers::train(&self.visual_params(), seed)?)
            }
        };
        Ok(Visual::new(
            self.visual_params(),
            classifiers,
            glance_vision::rng::mix(&[self.config.seed, stream]),
        )?)
    }

    /// The action space of the bottleneck's sight.
    pub fn set_actions(&self) -> SetActions {
        SetActions::new(self.config.sight())
    }

    /// An environment of the paper's preset on this run's world, its
    /// randomness from `stream_id` of the seed (replays, the Python env).
    pub fn env(&self, stream_id: u64) -> Env<'_, Symbolic, PaperActions, Rng> {
        Env::new(
            &self.world,
            Symbolic,
            PaperActions,
            &self.critic,
            stream(self.config.seed, stream_id),
        )
    }

    /// The states and actions of this run's `qtable.json`; `None` for a sight
    /// run on a map without road users (it keeps `policy.csv`).
    pub fn layout(&self) -> Option<Layout> {
        match self.preset {
            Preset::Paper | Preset::Visual(_) => Some(Layout::Paper),
            Preset::Roads(sight) => Some(Layout::roads(sight)),
            Preset::VisualRoads(_) => Some(Layout::roads(Sight::Cells(1))),
            Preset::Sets(_) => None,
        }
    }

    /// Number of states of this run's perception.
    pub fn n_states(&self) -> usize {
        match self.preset {
            Preset::Sets(_) => Signs::new(self.config.sight().digits()).n_states(),
            Preset::Roads(sight) => RoadView::new(sight).n_states(),
            Preset::VisualRoads(_) => RoadView::new(Sight::Cells(1)).n_states(),
            _ => crate::state::N_STATES,
        }
    }

    /// Number of actions of this run's action space.
    pub fn n_actions(&self) -> usize {
        match self.preset {
            Preset::Sets(_) | Preset::Roads(_) | Preset::VisualRoads(_) => {
                self.set_actions().n_actions()
            }
            _ => PaperActions.n_actions(),
        }
    }

    /// A state as a person reads it.
    pub fn format_state(&self, s: usize) -> String {
        match self.preset {
            Preset::Sets(_) => Signs::new(self.config.sight().digits()).format(s),
            Preset::Roads(sight) => RoadView::new(sight).format(s),
            Preset::VisualRoads(_) => RoadView::new(Sight::Cells(1)).format(s),
            _ => crate::state::format(s),
        }
    }

    /// Parse [`Setup::format_state`].
    pub fn parse_state(&self, code: &str) -> Option<usize> {
        match self.preset {
            Preset::Sets(_) => Signs::new(self.config.sight().digits()).parse(code),
            Preset::Roads(sight) => RoadView::new(sight).parse(code),
            Preset::VisualRoads(_) => RoadView::new(Sight::Cells(1)).parse(code),
            _ => crate::state::parse(code),
        }
    }

    /// An action as a person reads it (`F+FR`).
    pub fn format_action(&self, a: usize) -> String {
        match self.preset {
            Preset::Sets(_) | Preset::Roads(_) | Preset::VisualRoads(_) => {
                self.set_actions().name(a)
            }
            _ => PaperActions.name(a),
        }
    }

    /// Parse [`Setup::format_action`].
    pub fn parse_action(&self, name: &str) -> Option<usize> {
        match self.preset {
            Preset::Sets(_) | Preset::Roads(_) | Preset::VisualRoads(_) => {
                self.set_actions().parse(name)
            }
            _ => PaperActions.parse(name),
        }
    }

    /// The motor action and look of an action index (`None` out of range).
    pub fn decode(&self, a: usize) -> Option<(Motor, Look)> {
        (a < self.n_actions()).then(|| match self.preset {
            Preset::Sets(_) | Preset::Roads(_) | Preset::VisualRoads(_) => {
                self.set_actions().decode(a)
            }
            _ => PaperActions.decode(a),
        })
    }

    /// A fresh learner for this configuration: its method, rates and
    /// exploration, the carried values of [`Setup::initial`], and the
    /// attention baseline's restriction.
    pub fn learner(&self) -> Result<Agent, SetupError> {
        let mut agent = self.agent(self.n_states(), self.n_actions())?;
        if let Some(q) = &self.initial
            && !agent.seed_values(q)
        {
            return Err(SetupError::Learner(format!(
                "the carried Q-table is {} × {}, this run's {} × {}",
                q.n_states(),
                q.n_actions(),
                self.n_states(),
                self.n_actions()
            )));
        }
        match self.config.forced_groups() {
            Some(groups) => agent.with_forced(groups).map_err(|e| {
                SetupError::Learner(format!("attention = \"{}\": {e}", self.config.attention))
            }),
            None => Ok(agent),
        }
    }

    /// A fresh agent of this configuration's method, step sizes, exploration
    /// and `q_init` over `n_states × n_actions` (no baseline, no carried values).
    pub fn agent(&self, n_states: usize, n_actions: usize) -> Result<Agent, SetupError> {
        Agent::new(&self.config.agent_params(), n_states, n_actions)
            .map_err(|e| SetupError::Learner(e.to_string()))
    }
}

fn visual_params(config: &Config, mode: AttentionMode, road_users: bool) -> VisualParams {
    VisualParams {
        distractor_p: config.distractor_p as f32,
        mode,
        train_images: config.train_images,
        road_users,
        ..VisualParams::default()
    }
}
